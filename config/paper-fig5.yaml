# The paper's Fig. 5: pile growth on the platform from a shifted ring-like uniform source.
# Support: data/platform.tif (tools/mkdem.c), the unit square in 60 x 60 cells,
# gamma = L = 1 (repose angle 45 deg), w = 1 so that gamma L / w = 1 s.
# Snapshots (series.h5 and quicklook_001..003.png) at t = 1/3, 2/3 and 1
# = gamma L / (3 w), 2 gamma L / (3 w), gamma L / w; quicklook_000.png is
# the bare support (t = 0).  Open edges: sand that reaches them falls off.
# The support is steeper than gamma on its flank, so auto takes the qvi
# formulation (Prigozhin's quasi-variational inequality: sand never jumps
# a bare gap); `--set solver.formulation=obstacle` or `=full` runs the
# others.  Steps whose classification of bare steep faces does not settle
# are reported (exit 12): README, "The paper's scenes".
dem: ../data/platform.tif
material: sand
repose_angle_deg: 45
boundary: open
sources:
  - shape: ring
    rate_m_per_s: 1
    center: [0.35, 0.4]
    inner_m: 0.1
    outer_m: 0.22
time:
  end: 1
  step: 0.16666666666666667
  output_every: 0.33333333333333333
solver:
  formulation: auto
output:
  dir: out/paper-fig5
