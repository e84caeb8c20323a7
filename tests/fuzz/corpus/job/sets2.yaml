--set dem=[a.tif,b.asc]
--set sources[1]={shape: disk, discharge_m3_per_s: 1, center: [5, 5], radius_m: 2}
--set output.rasters=[depth]
dem: x.tif
time: {end: 2h}
sources:
  - &s {shape: ring, rate_m_per_s: 1e-6, center: [1, 2], inner_m: 1, outer_m: 5, start: 1min, end: 1h}
