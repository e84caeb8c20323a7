dem: [a.tif, "tiles/*.tif"]
time: {end: 1h, step: 10min}
sources:
  - {shape: uniform, rate_mm_per_h: 10}
