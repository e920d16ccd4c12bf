name: bad_case
robot: panda
world: tabletop
steps:
  - attach: {object: table, link: panda_hnd}
