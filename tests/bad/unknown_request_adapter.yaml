name: bad_case
robot: panda
world: tabletop
planning:
  ompl:
    request_adapters: [default_planning_request_adapters/FixEverything]
steps:
  - move: ready
