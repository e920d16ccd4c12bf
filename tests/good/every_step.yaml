# yaml-language-server: $schema=../../schema/task.schema.json
# A valid task that uses every step type at least once. It is not meant to run well: tests check that
# `manipctl validate` and the JSON Schema both accept it (tests/test_validate_cli.py, tests/test_schema.py)
# and that every registered step appears in some valid file (tests/test_registry.py).
name: every_step
description: Every step type once, on the Panda at the tabletop
robot: panda
world: tabletop
seed: 7
objects:
  cube:
    shape: box
    size: [0.04, 0.04, 0.04]
    pose: {xyz: [0.5, -0.2, 0.02]}
    mass: 0.05
regions:
  bin: {center: [0.5, 0.25, 0.02], size: [0.12, 0.12, 0.06]}
frames:
  wrist_camera: {parent: panda_hand, transform: {xyz: [0.05, 0.0, 0.04], rpy: [0.0, 0.0, 1.5707963]}}
steps:
  - name: ready
    move: ready
  - gripper: open
  - approach: {object: cube, distance: 0.1}
  - descend: {object: cube}
  - grasp: {object: cube, width: 0.03, max_effort: 40.0}
  - attach: {object: cube, touch_links: [panda_leftfinger, panda_rightfinger]}
  - retreat: {distance: 0.1}
  - move_relative: {translation: [0.0, 0.1, 0.0], frame: world}
  - cartesian:
      waypoints:
        - {xyz: [0.5, 0.2, 0.2], orientation: top_down, yaw: 0.3}
        - {xyz: [0.0, 0.0, 0.05], frame: wrist_camera}
  - place: {region: bin, approach: 0.1}
  - release: {object: cube, state: open}
  - detach: cube
  - allow_collision: {object: cube, with: [table, panda_hand]}
  - add_object:
      name: ball
      object: {shape: sphere, radius: 0.02, pose: {xyz: [0.4, 0.0, 0.02]}, mass: 0.02}
  - wait: 0.5
  - check: {object: cube, in_region: bin}
  - detect_grasps: {camera: overhead, region: bin, score_threshold: 0.3}
  - pick: {candidates: detected, max_candidates: 4}
  - pick: {object: ball, lift: 0.05}
  - remove_object: ball
  - name: home
    move: {named: home, planner: RRTConnect, planning_time: 2.0}
success:
  - {object: cube, in_region: bin}
  - {robot_at: home}
