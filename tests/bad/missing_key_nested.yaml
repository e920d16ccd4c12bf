name: bad_case
robot: panda
world: tabletop
objects:
  cube:
    shape: box
    pose: {xyz: [0.5, 0.0, 0.02]}
steps:
  - move: ready
