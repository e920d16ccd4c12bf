name: bad_case
robot: panda
world: tabletop
steps:
  - move: {named: ready, joints: [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.7]}
