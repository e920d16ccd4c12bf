name: bad_case
robot: panda
world: tabletop
steps:
  - retreat: {distance: -0.1}
