name: bad_case
robot: panda
world: tabletop
[a, b]: 1
steps:
  - move: ready
