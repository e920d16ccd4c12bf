name: bad_case
robot: panda
world: tabletop
steps:
  - check: {object: table, in_region: nowhere}
