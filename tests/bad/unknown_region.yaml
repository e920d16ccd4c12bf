name: bad_case
robot: panda
world: tabletop
regions:
  bin: {center: [0.5, 0.25, 0.02], size: [0.1, 0.1, 0.05]}
steps:
  - place: {region: bni}
