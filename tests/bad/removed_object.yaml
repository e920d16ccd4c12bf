name: bad_case
robot: panda
world: tabletop
steps:
  - remove_object: table
  - approach: {object: table}
