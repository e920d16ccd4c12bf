name: bad_case
robot: panda
world: tabletop
description: ringbell
steps:
  - move: ready
