dem: tiles/x[1].tif
material: sand
repose_angle_deg: 33
boundary: closed
nodata: wall
time: {end: 1d, output_every: 6h}
solver:
  tolerance: 1e-6
output: {dir: res, lake_threshold_m: 0, rasters: [], format: AAIGrid}
