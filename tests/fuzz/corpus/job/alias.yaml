dem: a.tif
time: {end: 1h}
l0: &a [x, x]
l1: &b [*a, *a]
sources:
  - {shape: raster, path: r.tif, discharge_m3_per_s: 2}
