name: bad_case
robot: panda
world: tabletop
steps:
  - move: ready
success:
  - {object: table, lifted: 0.1, held: true}
