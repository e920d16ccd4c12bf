# yaml-language-server: $schema=../schema/task.schema.json
# Panda on the tabletop: pick a cube on one side of a box obstacle and place it in a bin on the other side.
name: panda_pick_place
description: Panda picks a 4 cm cube and places it in a bin region, planning around a box obstacle
robot: panda
world: tabletop
seed: 0
planning:
  plan_request_params: {planning_attempts: 1, planning_time: 5.0, max_velocity_scaling_factor: 0.5}
objects:
  cube:
    shape: box
    size: [0.04, 0.04, 0.04]
    pose: {xyz: [0.5, -0.25, 0.02]}
    mass: 0.05
    friction: [1.0, 0.005, 0.0001]
    color: [0.85, 0.2, 0.2, 1.0]
  obstacle:
    shape: box
    size: [0.2, 0.06, 0.25]
    pose: {xyz: [0.5, 0.0, 0.125]}
    static: true
    color: [0.3, 0.3, 0.8, 1.0]
regions:
  bin: {center: [0.5, 0.25, 0.02], size: [0.12, 0.12, 0.06]}
steps:
  - move: {named: ready}
  - gripper: open
  - approach: {object: cube, distance: 0.10}
  - descend: {object: cube}
  - grasp: {object: cube, max_effort: 40.0}
  - retreat: {distance: 0.15}
  - place: {at: [0.5, 0.25, 0.025], approach: 0.15}
  - release: cube
  - retreat: {distance: 0.10}
  - move: {named: ready}
success:
  - {object: cube, in_region: bin}
  - {object: obstacle, unmoved: true}
