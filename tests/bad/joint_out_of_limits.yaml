name: bad_case
robot: panda
world: tabletop
steps:
  - move: {joints: {panda_joint1: 3.5}}
