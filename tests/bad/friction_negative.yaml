name: bad_case
robot: panda
world: tabletop
objects:
  ball: {shape: sphere, radius: 0.02, pose: {xyz: [0.5, 0.0, 0.02]}, friction: -1.0}
steps:
  - move: ready
