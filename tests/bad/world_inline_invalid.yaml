name: bad_case
robot: panda
world:
  objects:
    box: {shape: box, size: [0.1, 0.1], pose: {xyz: [0.5, 0.0, 0.05]}}
steps:
  - move: ready
