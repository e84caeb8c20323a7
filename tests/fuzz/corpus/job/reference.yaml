# reference.yaml - every key of a repose job, with its default, unit and
# allowed range.  This file is itself a valid job (`repose validate
# config/reference.yaml`); copy it and delete what you do not need.
#
# Conventions
#   - Unknown keys, wrong types and impossible values are errors, reported
#     as FILE:LINE:COL: key.path: what is wrong.  List indices count from 0.
#   - Any key can be overridden from the command line with
#     --set key.path=value (solver.r2=8, time.step=30min, dem=[a.tif,b.tif],
#     sources[0].rate_mm_per_h=5); the value is read as YAML and checked like
#     a value in the file, and errors name the override instead of a line.
#   - Durations are a number of seconds (3600) or a number with a unit:
#     s, min, h, d (90s, 10min, 1.5h, "30 s", 2d).
#   - Relative paths are resolved against the folder of the job file.
#   - Numbers are plain decimal numbers (4, 0.075, 1e-3); .inf and .nan are
#     refused, so are quoted numbers ("4").
#   - A section left empty (e.g. "solver:" with every key commented out)
#     takes all its defaults.

# dem: REQUIRED.  The terrain: any GDAL dataset name.  A relative file path
# is taken from this file's folder; GDAL's own names (/vsicurl/...,
# NETCDF:"f.nc":z) are passed through untouched.  Elevations in metres.
# A batch: a glob pattern (dem: tiles/*.tif) or a list of names and
# patterns (dem: [a.tif, "b/*.tif"]; quote a pattern that starts with '*',
# which YAML reads as an alias).  Patterns are expanded with glob(3) from
# this file's folder, and one that matches nothing is an error; the tiles
# are sorted by name, duplicates dropped, and each tile's outputs go to
# output.dir/<stem>/ (the file name without its extension), so two tiles
# must not share a stem.
dem: ../data/bowl.tif

# band: band of the DEM to read.  Integer >= 1.  Default 1.
band: 1

# material: what is poured.  water (default) | sand.
#   water: the angle of repose is 0 (gamma = 0), lakes are flat.
#   sand: piles stand at repose_angle_deg.
material: water

# repose_angle_deg: angle of repose in degrees.  Required for sand,
# 0 < angle < 90.  For water it must be absent or 0.  Default 0.
repose_angle_deg: 0

# boundary: what the edge of the DEM does.  open (default): material
# leaves the domain there | closed: a wall.
boundary: open

# nodata: what nodata cells do.  outlet (default): material falling in is
# lost | wall: they are walls.
nodata: outlet

# sources: where material is poured, a list (empty or absent: no source).
# Each source is a mapping:
#   shape: REQUIRED.  uniform | disk | ring | raster.
#     uniform: over the whole DEM.
#     disk:    center: [x, y] (map coordinates of the DEM, REQUIRED),
#              radius_m (metres, >= 0, REQUIRED).
#     ring:    center: [x, y] (REQUIRED), inner_m and outer_m (metres,
#              0 <= inner_m < outer_m, REQUIRED).
#     raster:  path (a GDAL dataset, REQUIRED, resolved like dem) whose
#              cells give the rate in m/s.
#   Exactly one intensity (none for raster, where only discharge_m3_per_s
#   may be given):
#     rate_mm_per_h       depth rate in mm/h, >= 0
#     rate_m_per_s        depth rate in m/s, >= 0
#     discharge_m3_per_s  total discharge in m^3/s spread over the shape's
#                         cells, >= 0
#   start: when the source starts, a duration >= 0.  Default 0.
#   end:   when it stops, a duration > start.  Default: never.
# Keys that do not belong to the shape (radius_m on uniform) are errors.
sources:
  - shape: uniform
    rate_mm_per_h: 10
    start: 0
    end: 1h
  - shape: disk
    discharge_m3_per_s: 0.5
    center: [500, 500]
    radius_m: 20
  - shape: ring
    rate_m_per_s: 1e-6
    center: [500, 500]
    inner_m: 100
    outer_m: 120
    start: 10min
  # - shape: raster
  #   path: rain.tif

time:
  # end: REQUIRED.  Simulated time, a duration > 0.
  end: 6h
  # step: time step, a duration, 0 < step <= end.  Default end / 10.
  step: 10min
  # output_every: interval between written outputs, a duration,
  # 0 < output_every <= end.  Default: step.
  output_every: 1h

# solver: the augmented Lagrangian solver (docs/MATH.md).  The ranges in
# brackets are those the paper ran with: values outside them are allowed
# but give a warning; impossible values are errors.
solver:
  # method: auto (default) | direct | alg.
  method: auto
  # r1, r2, r3: penalty weights, dimensionless, > 0.  Default 4 each.
  # Paper's range [1, 10].
  r1: 4
  r2: 4
  r3: 4
  # r4: penalty weight, dimensionless, > 0.  Default 0.075.
  # Paper's range [0.05, 0.1].
  r4: 0.075
  # theta: multiplier step factor, 0 < theta < 2.  Default 1.0.
  # Paper's range [0.8, 1.2].
  theta: 1.0
  # omega: over-relaxation factor of the inner solves, 0 < omega < 2.
  # Default 1.4.  Paper's range [1.2, 1.6].
  omega: 1.4
  # tolerance: convergence threshold of each step (section V criterion),
  # dimensionless, > 0.  Default 1e-3.
  tolerance: 1e-3
  # max_iterations: outer iterations per step, integer >= 1.  Default 300.
  max_iterations: 300
  # on_no_convergence: what a step that does not converge does.
  # warn (default): say so and go on | fail: stop with exit status 4.
  on_no_convergence: warn

output:
  # dir: folder for the outputs, resolved against this file's folder.
  # Default out.
  dir: out
  # lake_threshold_m: depth in metres above which a cell counts as lake,
  # >= 0.  Default 1e-3.
  lake_threshold_m: 1e-3
  # rasters: which rasters to write, a list of depth, surface, flux,
  # lakes.  Default all four; [] writes none.
  rasters: [depth, surface, flux, lakes]
  # format: GDAL driver short name of the rasters.  Default GTiff.
  format: GTiff
