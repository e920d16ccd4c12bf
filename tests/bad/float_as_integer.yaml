name: bad_case
robot: panda
world: tabletop
seed: 1.5
steps:
  - move: ready
