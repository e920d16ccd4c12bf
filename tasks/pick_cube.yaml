# yaml-language-server: $schema=../schema/task.schema.json
# Seed 002's SO-101 pick and place: home, open, approach, descend, grasp, retreat, place high, place, release,
# retreat, home, with the tutorial's coordinates (cube at (0.21, 0, 0.0125), place at (0, 0.20, 0.02),
# approach and retreat 5 cm). IK targets become joint goals seeded from the home pose, as the tutorial advises.
name: pick_cube
description: SO-101 picks a 2.5 cm cube and drops it in the drop zone (seed 002)
robot: so101
world: tabletop
seed: 0
planning:
  plan_request_params: {planning_attempts: 10, planning_time: 5.0, max_velocity_scaling_factor: 0.5}
  kinematics:
    arm:
      kinematics_solver: kdl_kinematics_plugin/KDLKinematicsPlugin
      kinematics_solver_timeout: 0.05
objects:
  cube:
    shape: box
    size: [0.025, 0.025, 0.025]
    pose: {xyz: [0.21, 0.0, 0.0125]}
    mass: 0.03
    friction: [1.2, 0.01, 0.0001]
    color: [0.9, 0.3, 0.1, 1.0]
regions:
  drop_zone: {center: [0.0, 0.20, 0.01], size: [0.06, 0.06, 0.04]}
steps:
  - name: home
    move: {named: home}
  - name: open
    gripper: gripper_open
  - name: approach
    approach: {object: cube, distance: 0.05}
  - name: descend
    descend: {object: cube}
  - name: grasp
    grasp: {object: cube, state: gripper_close}
  - name: retreat
    retreat: {distance: 0.05}
  - name: place
    place: {at: [0.0, 0.20, 0.02], approach: 0.05}
  - name: release
    release: {object: cube, state: gripper_open}
  - name: retreat_after_place
    retreat: {distance: 0.05}
  - name: back_home
    move: {named: home}
success:
  - {object: cube, in_region: drop_zone}
