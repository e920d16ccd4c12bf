name: bad_case
robot: panda
world: tabletop
planning:
  planner_configs:
    Fast: {type: geometric::RRTConect}
steps:
  - move: ready
