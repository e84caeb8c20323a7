# What `make demo` runs: a valley falling east with eight pits under a
# heavy storm; the pits fill, spill into each other and drain through
# the open edges.  Finishes in about a second.
dem: ../data/demo.tif
boundary: open
sources:
  - shape: uniform
    rate_mm_per_h: 40
    end: 18h
  - shape: disk
    center: [150, 400]
    radius_m: 60
    discharge_m3_per_s: 2
time:
  end: 24h
  step: 30min
  output_every: 2h
output:
  dir: out/demo
