name: bad_case
robot: panda
world: tabletop
steps:
  - move: ready
success:
  - {object: cub, lifted: 0.05}
