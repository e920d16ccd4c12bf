name: bad_case
robot: panda
world: tabletop
steps:
  - allow_collision: {object: table, with: [panda_leftfingr]}
