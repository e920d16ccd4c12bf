name: bad_case
robot: panda
world: tabletop
description: a: b
steps:
  - move: ready
