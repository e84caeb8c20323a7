--set solver.r2=8
--set time.step=30min
--set sources[0].rate_mm_per_h=5
dem: a.tif
time: {end: 1h}
sources:
  - {shape: uniform, rate_mm_per_h: 10}
