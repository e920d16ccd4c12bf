# yaml-language-server: $schema=../schema/task.schema.json
# Seed 000's ForceGrasp: the gripper closes on a light, delicate paper cup until the measured finger contact
# force reaches 5 N (effort never above 20 N), holds it, lifts it and checks it stayed in the hand.
name: force_grasp
description: Panda grasps a 15 g paper cup with 5 N of contact force, lifts it and puts it down again
robot: panda
world: tabletop
seed: 0
planning:
  plan_request_params: {planning_attempts: 1, planning_time: 5.0, max_velocity_scaling_factor: 0.5}
objects:
  cup:
    shape: cylinder
    radius: 0.03
    length: 0.09
    pose: {xyz: [0.45, -0.1, 0.045]}
    mass: 0.015
    friction: [1.0, 0.005, 0.0001]
    color: [0.95, 0.95, 0.9, 1.0]
steps:
  - move: {named: ready}
  - gripper: open
  - approach: {object: cup, distance: 0.1, height: 0.02}
  - descend: {object: cup, height: 0.02}
  - grasp: {object: cup, force: 5.0, max_effort: 20.0}
  - retreat: {distance: 0.1}
  - check: {object: cup, held: true}
  - place: {at: [0.45, 0.1, 0.045], approach: 0.1}
  - release: cup
  - retreat: {distance: 0.1}
  - move: {named: ready}
success:
  - {object: cup, near: [0.45, 0.1, 0.045], tolerance: 0.02}
  - {object: cup, upright: true}
