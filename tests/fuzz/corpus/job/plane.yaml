# A plane falling east at slope 0.01 with open edges under uniform rain:
# no lake; outflow equals inflow; |q| grows linearly downslope (q = w x).
dem: ../data/plane.tif
boundary: open
sources:
  - shape: uniform
    rate_mm_per_h: 10
time:
  end: 2h
  step: 30min
output:
  dir: out/plane
