name: bad_case
robot: panda
world: tabletop
seed: true
steps:
  - move: ready
