name: bad_case
robot: panda
world: tabletop
steps:
  - move_relative: {translation: [0.0, 0.0, 0.0]}
