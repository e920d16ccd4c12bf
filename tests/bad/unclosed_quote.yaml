name: bad_case
robot: panda
world: tabletop
description: 'no end
steps:
  - move: ready
