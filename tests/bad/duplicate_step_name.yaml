name: bad_case
robot: panda
world: tabletop
steps:
  - name: go
    move: ready
  - name: go
    move: home
