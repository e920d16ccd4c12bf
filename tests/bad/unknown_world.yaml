name: bad_case
robot: panda
world: tabeltop
steps:
  - move: ready
