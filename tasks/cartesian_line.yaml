# yaml-language-server: $schema=../schema/task.schema.json
# Seed 000, example 3: five waypoints 10 cm apart along a straight line from the current TCP pose,
# executed only if at least 95 % of the path is feasible.
name: cartesian_line
description: Straight-line Cartesian path through five waypoints 10 cm apart (fraction >= 0.95 or fail)
robot: panda
world: tabletop
seed: 0
steps:
  - name: start
    move: {pose: {xyz: [0.30, -0.20, 0.35], orientation: top_down}}
  - name: line
    cartesian:
      relative: true
      waypoints:
        - {xyz: [0.0, 0.0, 0.0]}
        - {xyz: [0.0, 0.1, 0.0]}
        - {xyz: [0.0, 0.2, 0.0]}
        - {xyz: [0.0, 0.3, 0.0]}
        - {xyz: [0.0, 0.4, 0.0]}
      eef_step: 0.01
      jump_threshold: 0.0
      min_fraction: 0.95
