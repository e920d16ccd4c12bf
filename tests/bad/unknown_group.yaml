name: bad_case
robot: panda
world: tabletop
steps:
  - move: {named: ready, group: arms}
