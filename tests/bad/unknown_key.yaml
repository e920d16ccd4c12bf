name: bad_case
robot: panda
world: tabletop
sed: 3
steps:
  - move: ready
