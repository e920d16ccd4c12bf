name: bad_case
robot: panda
world: tabletop
steps:
  - place: {at: [0.5, 0.2, 0.02], height: 0.02}
