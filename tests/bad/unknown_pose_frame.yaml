name: bad_case
robot: panda
world: tabletop
steps:
  - move: {pose: {xyz: [0.3, 0.0, 0.3], frame: panda_lnk8}}
