name: bad_case
robot: panda
world: tabletop
seed: -1
steps:
  - move: ready
