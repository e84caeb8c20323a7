# The paper's Fig. 6: two reservoirs joined over a sill, a point source
# above the right (east) one.  DEM: `make data` (tools/mkdem.c): two
# paraboloids of curvature 0.004 /m, the west one 1 m deeper; the sill
# runs north-south at x = 300.6 m, lowest on the axis (about 39.5 m).
# Expected (docs/MATH.md 2): the east reservoir fills alone until
# t1 = V_A(Hs)/Q (about 17 h); then it stays at the sill and a river
# carries Q into the west one, which fills until t2 = t1 + V_B(Hs)/Q;
# then one lake.
dem: ../data/two-reservoirs.tif
material: water
boundary: closed
sources:
  - shape: disk
    center: [405, 145]
    radius_m: 0          # under one cell: a point source
    discharge_m3_per_s: 10
time:
  end: 48h
  step: 1h
  output_every: 1h
output:
  dir: out/two-reservoirs
