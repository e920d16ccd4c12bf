name: bad_case
robot: panda
world: tabletop
steps:
  - pick: {max_candidates: 4}
