# reference.yaml - every key of a repose job, with its default, unit and
# allowed range.  This file is itself a valid job (`repose validate
# config/reference.yaml`) and runs (`repose run config/reference.yaml`
# writes into config/out/reference/); copy it and delete what you do not
# need.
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
#     refused, so are quoted numbers ("4") and numbers tagged as strings
#     (!!str 4), and numbers too small for a double's normal range (1e-320:
#     they would silently become 0 or lose their digits).
#   - YAML merge keys (<<: *anchor) are not supported: write the keys out.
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
#   An intensity is a number, or a hyetograph, the intensity over time in
#   the key's unit:
#     an inline list of [time, intensity] points, times durations from the
#       run's start, increasing: [[0, 0], [1h, 20], [3h, 5], [6h, 0]]
#     {csv: FILE}: a CSV file (resolved like dem) whose header names the
#       columns time and rate (others are ignored), one point a row, times
#       written as durations (3600, 90s, 1h); read with GDAL's CSV driver.
#   interpolate: how a hyetograph's points are joined.  step (default):
#     each value holds until the next point; linear: straight lines between
#     points.  Before the first point the intensity is 0; from the last
#     point on, the last value holds (end a storm with a 0).  Each step's
#     volume is the exact integral of the intensity over the step.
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
    center: [200, 200]
    radius_m: 20
  - shape: ring
    rate_m_per_s: 1e-6
    center: [200, 200]
    inner_m: 100
    outer_m: 120
    start: 10min
  - shape: uniform
    rate_mm_per_h: [[0, 0], [1h, 20], [3h, 5], [6h, 0]]
    interpolate: linear
  # - shape: uniform
  #   rate_mm_per_h: {csv: storm.csv}
  # - shape: raster
  #   path: rain.tif

# losses: water taken from where it stands (infiltration, evaporation), a
# list like sources (empty or absent: none), with the same shapes, start,
# end and hyetographs, but a rate only (rate_mm_per_h or rate_m_per_s; no
# discharge).  After each step a cell loses min(rate x step, its depth):
# never more than the water standing there, never below the ground; dry
# cells lose nothing.  The volume taken is volume_lost in series.h5,
# steps.csv and summary.json, and the mass balance is
# in = stored + out + lost.  Water only (a job error for sand).
losses:
  - shape: uniform
    rate_mm_per_h: 1

time:
  # start: the date and time of t = 0, ISO 8601: 2024-06-01T12:00:00Z,
  # "2024-06-01 14:00:00+02:00", 2024-06-01 (midnight UTC); no zone means
  # UTC.  It dates the snapshots (series.h5's time is "seconds since" it,
  # the quicklooks' time stamps).  Default 1970-01-01T00:00:00Z.
  start: 1970-01-01T00:00:00Z
  # end: REQUIRED.  Simulated time, a duration > 0.
  end: 6h
  # step: time step, a duration, 0 < step <= end.  Default end / 10.
  # At most 10^7 steps (end / step) and 10^5 snapshots (end /
  # output_every): a job beyond either is refused, naming the counts; a
  # series that may not fit on the disk gets a warning.
  step: 10min
  # output_every: interval between written outputs, a duration,
  # 0 < output_every <= end.  Default: step.  One that is not a multiple
  # of step is warned of: each snapshot is taken at the end of the first
  # step that ends at or after a multiple of output_every (and the last).
  output_every: 1h

# solver: the augmented Lagrangian solver (docs/MATH.md).  The ranges in
# brackets are those the paper ran with: values outside them are allowed
# but give a warning; impossible values are errors.
solver:
  # method: auto (default) | direct | alg.  Sand always runs alg (the
  # augmented Lagrangian of src/solve/sand.c); direct is water's exact step and a
  # job error for sand.
  method: auto
  # formulation (sand only; a job error for water): how much of the model
  # a step solves.  auto (default): reduced when no cell of the support is
  # steeper than gamma, else qvi; the choice and why are in the log and
  # summary.json.  reduced: q and p only, h from mass conservation (refused
  # on a steeper support).  qvi: Prigozhin's quasi-variational inequality,
  # the reduced problem with bare steep faces bounded by their own slope,
  # solved as a fixed point of convex projections (src/solve/sand.c
  # section 1): sand slides down bare steep support and never crosses bare
  # gentle ground.  full: the paper's (10)-(21); it stalls and says so.
  # obstacle: the full problem without the downhill constraints (12)-(13);
  # convex, but sand may jump bare ground, and a step that carries sand
  # over bare support flatter than gamma is reported as not converged
  # (README, "Sand").
  formulation: auto
  # r1, r2, r3: penalty weights, dimensionless, > 0.  Default 4 each.
  # Paper's range [1, 10].  r3 weighs the friction split p = q (14) and is
  # used by sand only (scaling: src/solve/sand.c section 3).
  r1: 4
  r2: 4
  r3: 4
  # r4: penalty weight, dimensionless, > 0.  Default 0.075.
  # Paper's range [0.05, 0.1].
  r4: 0.075
  # theta: multiplier step factor, 0 < theta <= 2.  Default 1.0.
  # Paper's range [0.8, 1.2].
  theta: 1.0
  # omega: over-relaxation factor of the inner solves, 0 < omega < 2.
  # Default 1.4.  Paper's range [1.2, 1.6].
  omega: 1.4
  # tolerance: convergence threshold of each step (section V criterion),
  # dimensionless, > 0.  Default 1e-3.  Sand: at 1e-3 a pile's toe may
  # keep a thin skirt (on a 658 m pile, up to 0.45 m of sand on cells the
  # converged pile leaves bare); 1e-5 removes nearly all of it for about
  # 1.9 times the CPU time on README's 1024 x 1024 crop (README, Limits).
  tolerance: 1e-3
  # flat_threshold_m: the solvers' own depth threshold in metres, > 0:
  # alg's flat faces and wet cells (the outflow faces of (13), the lakes of
  # section V's criterion), sand's sand cells (the repose residual).
  # Default 1e-3.  (output.lake_threshold_m is for the outputs only.)
  flat_threshold_m: 1e-3
  # max_iterations: outer iterations per step, integer >= 1.  Default 300
  # for water, 20000 for sand (its ADMM contracts slowly).
  max_iterations: 300
  # on_no_convergence: what a step that does not converge does.
  # warn (default): say so and go on | fail: stop with exit status 4.
  on_no_convergence: warn
  # connectivity: the direct method's stencil, 4 (default, the paper's
  # five-point stencil) | 8 (also corner neighbours, as D8 tools:
  # richdem, Fill-Spill-Merge, TauDEM).  Floods, lakes and lakes.tif follow
  # it; a corner transfer's flux is split onto its two L-shaped face paths.
  # alg and sand solve on the five-point stencil: 8 is a job error there.
  connectivity: 4
  # routing: how direct sends water off a cell, proportional (default: to
  # every lower neighbour by slope times face width) | steepest (all to the
  # steepest lower neighbour, as single-direction tools).  Direct only.
  routing: proportional
  # window: sand only.  auto (default): each step is solved on the active
  # window, the rectangle where the sand can be (its bounding box and that
  # of the step's input, widened by the reach of a pile of the step's
  # volume), with a closed edge inside the DEM; a step whose sand or flux
  # comes within two cells of that edge is solved again on a wider window,
  # so the answer is the whole DEM's.  off: every step on the whole DEM.
  window: auto

output:
  # dir: folder for the outputs, resolved against this file's folder.
  # Default out.  This file writes into out/reference.
  dir: out/reference
  # lake_threshold_m: a cell is lake when its depth is greater than this,
  # in metres, >= 0 (lakes.tif, lake counts and areas in the series and
  # summary, output.compare_with; the same rule as `repose compare
  # --threshold-m` and `repose fill --threshold-m`).  It does not change
  # the solution (solver.flat_threshold_m is the solvers').  Default 1e-3.
  lake_threshold_m: 1e-3
  # rasters: which rasters to write, a list of depth, surface, flux,
  # lakes.  Default all four; [] writes none.
  rasters: [depth, surface, flux, lakes]
  # format: GDAL driver short name of the rasters.  Default GTiff;
  # AAIGrid writes ESRI ASCII that landlab's read_esri_ascii loads.
  # Every raster declares nodata and holds it on the DEM's nodata cells:
  # the DEM's nodata value when it has one, else NaN (-9999 in ESRI ASCII);
  # lakes.tif's nodata is -1 (0 means "no lake").
  format: GTiff
  # quicklooks: true (default) | false.  true writes quicklook_NNN.png
  # (000 the start, then one per snapshot) and timeseries.png; false none
  # (batches of many tiles).  steps.csv is written either way.
  quicklooks: true
  # overviews: true (default) | false.  GeoTIFF (and COG) rasters get
  # overviews at 2, 4, 8, ... down to 256 pixels, averaged for measured
  # fields (depth, surface, flux), nearest for lakes.tif's labels.
  overviews: true
  # compare_with: a reference lake raster (a depth raster, a lake mask, a
  # landlab .asc/.nc file: what `repose compare` reads), resolved against
  # this file's folder.  The final depth is compared with it and the
  # metrics (IoU, per-lake matching, depth and volume errors) go into
  # summary.json under "compare".  Default: none.
  # compare_with: ../refs/lakes.tif
  # flux: true (default) | false.  false skips the flux entirely: no flux
  # raster (flux in rasters is then a job error), no flux_x and flux_y in
  # series.h5, and the direct method neither records nor solves it (faster,
  # 24 bytes a cell less), for batches that want lakes only.
  flux: true
  # checkpoint_every: wall time between periodic checkpoints, a duration
  # > 0 (a run killed by SIGKILL or the OOM killer loses at most this much;
  # `repose run JOB --resume` continues from the last one).  Default 10min.
  checkpoint_every: 10min
