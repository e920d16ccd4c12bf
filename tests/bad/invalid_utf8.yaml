name: bad_case
robot: panda
world: tabletop
description: café
steps:
  - move: ready
