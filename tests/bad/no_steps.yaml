name: bad_case
robot: panda
world: tabletop
steps: []
