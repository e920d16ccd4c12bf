name: bad_case
robot: panda
world: tabletop
steps:
  - cartesian:
      waypoints: [{xyz: [0.0, 0.0, 0.1]}]
      relative: yes
