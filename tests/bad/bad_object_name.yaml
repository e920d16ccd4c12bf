name: bad_case
robot: panda
world: tabletop
objects:
  my cube: {shape: sphere, radius: 0.02, pose: {xyz: [0.5, 0.0, 0.02]}}
steps:
  - move: ready
