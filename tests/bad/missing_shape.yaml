name: bad_case
robot: panda
world: tabletop
objects:
  cube:
    size: [0.04, 0.04, 0.04]
    pose: {xyz: [0.5, 0.0, 0.02]}
steps:
  - move: ready
