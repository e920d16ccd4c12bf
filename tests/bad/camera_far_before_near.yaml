name: bad_case
robot: panda
world: tabletop
cameras:
  wrist: {pose: {xyz: [0.0, 0.0, 0.0]}, near: 1.0, far: 0.5}
steps:
  - move: ready
