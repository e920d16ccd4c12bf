name: bad_case
robot: panda
world: tabletop
planning:
  planner_configs:
    Fast: {type: geometric::RRTConnect, rnage: 0.1}
steps:
  - move: ready
