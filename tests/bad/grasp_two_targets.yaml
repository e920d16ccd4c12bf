name: bad_case
robot: panda
world: tabletop
steps:
  - grasp: {width: 0.02, force: 20.0}
