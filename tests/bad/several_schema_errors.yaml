name: bad_case
robot: panda
world: tabletop
objects:
  my cube: {shape: sphere, radius: -1.0, pose: {xyz: [0.5, 0.0, 0.02]}}
  box: {shape: box, size: [0.1, 0.1], pose: {xyz: [0.5, 0.2, 0.05]}, friction: true}
steps:
  - move: ready
