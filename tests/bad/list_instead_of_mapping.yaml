name: bad_case
robot: panda
world: tabletop
objects: [cube]
steps:
  - move: ready
