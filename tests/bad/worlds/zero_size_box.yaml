name: zero_size_box
objects:
  table: {shape: box, size: [1.2, 1.2, 0.0], pose: {xyz: [0.3, 0.0, -0.02]}}
