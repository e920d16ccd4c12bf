# yaml-language-server: $schema=../schema/task.schema.json
# Seed 000's GraspPlanner / MTC's GenerateGraspPose: grasps sampled around a standing cylinder (top-down and side
# approaches, one every 22.5 deg), checked for collision-free IK at pre-grasp and grasp, scored (top-down
# preference, fit, clearance, closeness to the current state) and ranked; `pick` executes the best reachable one
# and falls back to the next when one fails. A box next to the cylinder blocks part of the side grasps.
name: grasp_planner
description: Panda picks a standing cylinder with the best of 16 ranked grasp candidates, then sets it down
robot: panda
world: tabletop
seed: 0
planning:
  plan_request_params: {planning_attempts: 1, planning_time: 5.0, max_velocity_scaling_factor: 0.5}
objects:
  can:
    shape: cylinder
    radius: 0.025
    length: 0.12
    pose: {xyz: [0.5, 0.1, 0.06]}
    mass: 0.1
    friction: [1.0, 0.005, 0.0001]
    color: [0.2, 0.6, 0.3, 1.0]
  crate:
    shape: box
    size: [0.08, 0.2, 0.1]
    pose: {xyz: [0.62, 0.1, 0.05]}
    static: true
    color: [0.6, 0.5, 0.3, 1.0]
steps:
  - move: {named: ready}
  - pick: {object: can, max_candidates: 16, angle_step: 0.3927, pre_grasp: 0.1, lift: 0.1}
  - check: {object: can, held: true}
  - place: {at: [0.45, -0.15, 0.061], approach: 0.1}
  - release: can
  - retreat: {distance: 0.1}
  - move: {named: ready}
success:
  - {object: can, near: [0.45, -0.15, 0.06], tolerance: 0.02}
  - {object: can, upright: true}
  - {object: crate, unmoved: true}
