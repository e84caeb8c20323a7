# A paraboloid bowl h0 = 0.01 r^2 (40 x 40 cells of 10 m) under uniform
# rain: one flat lake whose level H solves sum (H - h0)^+ dx dy = volume.
dem: ../data/bowl.tif
boundary: closed
sources:
  - shape: uniform
    rate_mm_per_h: 20
time:
  end: 12h
  step: 1h
output:
  dir: out/bowl
