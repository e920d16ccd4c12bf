name: bad_case
robot: panda
world: tabletop
planning:
  amr: {default_planner_config: RRTConnect}
steps:
  - move: ready
