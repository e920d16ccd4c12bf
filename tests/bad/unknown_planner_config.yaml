name: bad_case
robot: panda
world: tabletop
planning:
  arm: {planner_configs: [RRTConect]}
steps:
  - move: ready
