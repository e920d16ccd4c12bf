name: bad_case
robot: panda
world: 3
steps:
  - move: ready
