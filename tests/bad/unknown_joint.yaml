name: bad_case
robot: panda
world: tabletop
steps:
  - move: {joints: {panda_joint9: 0.0}}
