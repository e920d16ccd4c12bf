name: unknown_key
floor: true
lihgts:
  - {pos: [0.0, 0.0, 1.5]}
