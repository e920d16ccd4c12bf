name: bad_case
robot: panda
world: tabletop
steps:
  - wait: !!python/object/apply:os.system [echo]
