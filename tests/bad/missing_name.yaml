robot: panda
world: tabletop
steps:
  - move: ready
