name: bad_case
robot: panda
world: tabletop
steps:
  - move: ready
success:
  - {lifted: 0.1}
