#!/bin/sh
# test_outputs.sh - what a run writes besides the solution, checked the way
# the tools people use would read it:
#   - series.h5 decoded by xarray (decode_cf): dates from time.start, the
#     fill value on nodata cells (NaN after decoding, never 0), CF
#     attributes, the grid mapping of a UTM DEM, cell bounds; and GDAL's
#     netCDF driver reading NETCDF:"series.h5":depth with its CRS;
#   - rasters: nodata declared on depth, surface, flux and lakes (-1), held
#     on the nodata cells; overviews on a large enough GeoTIFF; REPOSE_JOB
#     and summary.json's job_file absolute;
#   - quicklooks (water) of about 800 pixels, timeseries.png, steps.csv
#     with one row per step and series.h5's columns; output.quicklooks:
#     false writes no PNG;
#   - summary.json's audit fields (times, host, commit, CRS, EPSG, cell
#     counts, largest lakes, the log's notes).
# Needs gdal-bin and Debian's python3-xarray and python3-netcdf4 (skips
# with exit 77 without them).
set -u
. "$(dirname "$0")/../lib.sh"
PY=/usr/bin/python3
for t in gdalinfo gdal_translate gdallocationinfo; do
    command -v $t >/dev/null 2>&1 || { echo "skip: $t (gdal-bin) not installed"; exit 77; }
done
$PY -c 'import xarray, netCDF4' 2>/dev/null ||
    { echo "skip: python3-xarray and python3-netcdf4 (Debian) not installed"; exit 77; }
scratch outputs
ok() { pass "$*"; }
rp() { "$BUILD/repose" "$@"; }

# A 7 x 5 pit with two nodata cells (NW corner and one in the east), 10 m
# cells, tagged UTM 33N.
cat >"$T/pit.asc" <<'EOF'
ncols 7
nrows 5
xllcorner 500000
yllcorner 5000000
cellsize 10
NODATA_value -9999
-9999 9 9 9 9 9 9
9 6 6 6 6 6 9
9 6 1 2 3 4 4
9 6 6 6 6 -9999 9
9 9 9 9 9 9 9
EOF
gdal_translate -q -a_srs EPSG:32633 "$T/pit.asc" "$T/pit.tif" || exit 1
cat >"$T/pit.yaml" <<EOF
dem: pit.tif
boundary: closed
nodata: wall
sources:
  - shape: uniform
    rate_mm_per_h: 100
time:
  start: 2024-06-01T12:00:00Z
  end: 2h
  step: 30min
  output_every: 1h
output:
  dir: out
EOF
(cd "$T" && "$OLDPWD/$BUILD/repose" run pit.yaml --quiet) || bad "the pit run failed"
O=$T/out

# ---- series.h5 through xarray --------------------------------------------
$PY - "$O/series.h5" <<'EOF' || bad "xarray: series.h5 is not what CF readers expect"
import sys, numpy as np, xarray as xr
ds = xr.open_dataset(sys.argv[1], engine="netcdf4", decode_cf=True)
errors = []
def need(cond, what):
    if not cond:
        errors.append(what)
t = ds["time"].values
need(np.issubdtype(t.dtype, np.datetime64), "time is not decoded to dates: %s" % t.dtype)
need(str(t[0])[:19] == "2024-06-01T13:00:00", "first snapshot at %s, not 13:00" % t[0])
need(str(ds["step"].values[0])[:19] == "2024-06-01T12:30:00", "first step at %s" % ds["step"].values[0])
need(ds["time"].encoding.get("calendar") == "standard", "calendar %s" % ds["time"].encoding.get("calendar"))
d = ds["depth"]
need(d.dims == ("time", "y", "x"), "depth dims %s" % (d.dims,))
need(d.encoding.get("_FillValue") == -9999.0, "depth _FillValue %s (the DEM's nodata)" % d.encoding.get("_FillValue"))
# y is north first: row 0 is the north row; the NW cell and (5, 3) are nodata
need(bool(np.isnan(d.values[-1, 0, 0])), "the NW nodata cell is not fill: %s" % d.values[-1, 0, 0])
need(bool(np.isnan(d.values[-1, 3, 5])), "the east nodata cell is not fill")
need(float(d.values[-1, 2, 2]) > 0.0, "no water in the pit")
need(int(np.isnan(d.values[-1]).sum()) == 2, "%d fill cells, not 2" % int(np.isnan(d.values[-1]).sum()))
need(np.nanmin(d.values) >= 0.0, "negative depth")
for v in ("depth", "flux_x", "flux_y"):
    a = ds[v].attrs
    need("units" in a and "long_name" in a, "%s lacks units or long_name" % v)
    need(a.get("grid_mapping") == "crs" or "grid_mapping" in ds[v].encoding, "%s has no grid_mapping" % v)
need(d.attrs.get("standard_name") == "flood_water_thickness", "depth standard_name %s" % d.attrs.get("standard_name"))
crs = ds["crs"].attrs
need(crs.get("grid_mapping_name") == "transverse_mercator", "grid_mapping_name %s" % crs.get("grid_mapping_name"))
need(abs(crs.get("longitude_of_central_meridian", 0) - 15.0) < 1e-12, "central meridian")
need(abs(crs.get("scale_factor_at_central_meridian", 0) - 0.9996) < 1e-12, "scale factor")
need("crs_wkt" in crs and "UTM zone 33N" in crs["crs_wkt"], "crs_wkt")
need(ds["x"].attrs.get("bounds") == "x_bnds" and ds["y"].attrs.get("bounds") == "y_bnds", "bounds attributes")
xb = ds["x_bnds"].values
need(xb.shape == (7, 2) and xb[0, 0] == 500000.0 and xb[0, 1] == 500010.0, "x_bnds %s" % xb[:1])
need(ds["x"].attrs.get("standard_name") == "projection_x_coordinate", "x standard_name")
for v in ("volume_in", "volume_stored", "volume_out", "volume_lost", "mass_error", "lake_area",
          "lake_count", "iterations", "residual", "wall_seconds"):
    need(v in ds and ds[v].dims == ("step",), "per-step %s" % v)
need(ds.attrs.get("Conventions") == "CF-1.8", "Conventions")
if errors:
    print("\n".join(errors))
    sys.exit(1)
print("xarray decodes series.h5: dates from time.start, the DEM's nodata as _FillValue on the 2 nodata cells (NaN once decoded), CF attributes")
EOF
[ $fail -eq 0 ] && ok "xarray decode_cf: dates, fill, attributes, grid mapping, bounds"
gi=$(gdalinfo "NETCDF:\"$O/series.h5\":depth" 2>&1)
echo "$gi" | grep -q 'UTM zone 33N' || bad "GDAL's netCDF driver does not see the CRS"
echo "$gi" | grep -q 'Pixel Size = (10.000000000000000,-10.000000000000000)' ||
    bad "GDAL's netCDF driver does not see the grid: $(echo "$gi" | grep -i 'pixel size')"
[ $fail -eq 0 ] && ok "gdalinfo NETCDF:\"series.h5\":depth: CRS and grid"

# ---- rasters ------------------------------------------------------------------
for r in depth surface flux; do
    gdalinfo "$O/$r.tif" | grep -q 'NoData Value=-9999' || bad "$r.tif declares no nodata"
    v=$(gdallocationinfo -valonly "$O/$r.tif" 0 0 | head -n 1)
    [ "$v" = "-9999" ] || bad "$r.tif holds $v on a nodata cell"
done
v=$(gdallocationinfo -valonly "$O/flux.tif" 5 3 | head -n 1)
[ "$v" = "-9999" ] || bad "flux.tif holds $v on the east nodata cell"
gdalinfo "$O/lakes.tif" | grep -q 'NoData Value=-1' || bad "lakes.tif declares no nodata -1"
[ "$(gdallocationinfo -valonly "$O/lakes.tif" 0 0)" = "-1" ] || bad "lakes.tif nodata cell is not -1"
[ "$(gdallocationinfo -valonly "$O/lakes.tif" 2 2)" = "1" ] || bad "lakes.tif: the pit is not lake 1"
gdalinfo "$O/depth.tif" | grep -q "REPOSE_JOB=$T/pit.yaml" || bad "REPOSE_JOB is not the absolute path"
grep -q "\"job_file\": \"$T/pit.yaml\"" "$O/summary.json" || bad "summary.json job_file is not absolute"
[ $fail -eq 0 ] && ok "rasters: nodata on depth, surface, flux and lakes (-1), held on nodata cells; absolute job path"

# A DEM without a nodata value: NaN is the declared nodata (no cell needs it).
gdal_translate -q -a_nodata none -outsize 300 300 -r bilinear -a_srs EPSG:32633 \
    "$(pwd)/data/demo.tif" "$T/big.tif" || exit 1
cat >"$T/big.yaml" <<EOF
dem: big.tif
sources:
  - shape: uniform
    rate_mm_per_h: 20
time:
  end: 2h
  step: 1h
output:
  dir: big
EOF
(cd "$T" && "$OLDPWD/$BUILD/repose" run big.yaml --quiet) || bad "the 300 x 300 run failed"
gdalinfo "$T/big/depth.tif" | grep -q 'NoData Value=nan' || bad "depth.tif without DEM nodata: not NaN"
gdalinfo "$T/big/depth.tif" | grep -q 'Overviews: 150x150' || bad "depth.tif has no overview"
gdalinfo "$T/big/lakes.tif" | grep -q 'Overviews: 150x150' || bad "lakes.tif has no overview"
[ $fail -eq 0 ] && ok "NaN nodata without a DEM nodata; overviews on a 300 x 300 GeoTIFF"
(cd "$T" && "$OLDPWD/$BUILD/repose" run big.yaml --quiet --set output.overviews=false \
    --set output.dir=big-noov) || bad "overviews: false run failed"
gdalinfo "$T/big-noov/depth.tif" | grep -q 'Overviews' && bad "output.overviews: false still wrote overviews"

# ---- pictures and the table -------------------------------------------------------
for f in quicklook_000.png quicklook_001.png quicklook_002.png timeseries.png steps.csv; do
    [ -s "$O/$f" ] || bad "no $f"
done
size=$(gdalinfo "$T/big/quicklook_001.png" | sed -n 's/^Size is //p')
w=${size%%,*}
[ "$w" -ge 800 ] && [ "$w" -le 1000 ] || bad "quicklook is $size pixels, not about 800 wide"
rows=$(($(wc -l <"$O/steps.csv") - 1))
[ "$rows" -eq 4 ] || bad "steps.csv has $rows rows, not the 4 steps"
head -n 1 "$O/steps.csv" | grep -qx 'time_s,volume_in,volume_stored,volume_out,volume_lost,mass_error,lake_area,lake_count,iterations,residual,wall_seconds' ||
    bad "steps.csv header: $(head -n 1 "$O/steps.csv")"
$PY - "$O/steps.csv" "$O/series.h5" <<'EOF' || bad "steps.csv differs from series.h5"
import csv, sys, netCDF4
rows = list(csv.DictReader(open(sys.argv[1])))
nc = netCDF4.Dataset(sys.argv[2])
for k, r in enumerate(rows):
    for v in ("volume_in", "volume_stored", "volume_out", "lake_count"):
        if float(r[v]) != float(nc[v][k]):
            sys.exit("row %d %s: %s vs %s" % (k, v, r[v], nc[v][k]))
EOF
(cd "$T" && "$OLDPWD/$BUILD/repose" run pit.yaml --quiet --set output.quicklooks=false \
    --set output.dir=noql) || bad "quicklooks: false run failed"
ls "$T/noql" | grep -q '\.png$' && bad "output.quicklooks: false still wrote PNGs"
[ -s "$T/noql/steps.csv" ] || bad "output.quicklooks: false dropped steps.csv"
[ $fail -eq 0 ] && ok "quicklooks of ${size} pixels, timeseries.png, steps.csv = series.h5; quicklooks: false writes none"

# ---- summary.json ------------------------------------------------------------------
$PY - "$O/summary.json" "$T/big/summary.json" <<'EOF' || bad "summary.json audit fields"
import json, re, sys
s = json.load(open(sys.argv[1]))
iso = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$")
errors = []
def need(c, w):
    if not c:
        errors.append(w)
need(iso.match(s["started_utc"]) and iso.match(s["finished_utc"]), "timestamps")
need(s["started_utc"] <= s["finished_utc"], "start after end")
need(s["host"], "host")
need(s["repose_commit"], "commit")
need(s["grid"]["crs"]["epsg"] == 32633, "epsg %s" % s["grid"]["crs"]["epsg"])
need("UTM zone 33N" in s["grid"]["crs"]["wkt"], "wkt")
c = s["grid"]["cells"]
need(c["nodata"] == 2 and c["wall"] == 2 and c["active"] + c["outlet"] + c["wall"] == 35, "cells %s" % c)
need(s["depth_max_m"] > 0, "depth_max_m")
L = s["lakes"]["largest"]
need(len(L) == 1 and L[0]["id"] == 1, "largest lakes %s" % L)
need(500010 < L[0]["centroid"][0] < 500060 and 5000010 < L[0]["centroid"][1] < 5000040, "centroid %s" % L[0]["centroid"])
need(abs(L[0]["volume_m3"] - s["lakes"]["volume_m3"]) <= 1e-9 * s["lakes"]["volume_m3"], "lake volume")
need(s["job"]["time"]["start"] == "2024-06-01T12:00:00Z", "time.start")
need(isinstance(s["log"], list), "log list")
b = json.load(open(sys.argv[2]))
areas = [l["area_m2"] for l in b["lakes"]["largest"]]
need(len(areas) == min(10, b["lakes"]["count"]) and areas == sorted(areas, reverse=True), "largest sorted: %s" % areas)
if errors:
    sys.exit("\n".join(errors))
EOF
# a note: line reaches summary.json's log
gdal_translate -q -a_srs EPSG:4326 -a_ullr 10 45.0008 10.0011 45 "$T/pit.asc" "$T/geo.tif"
sed 's/pit.tif/geo.tif/; s/dir: out/dir: geo/' "$T/pit.yaml" >"$T/geo.yaml"
(cd "$T" && "$OLDPWD/$BUILD/repose" run geo.yaml --quiet --set solver.r1=20 2>"$T/geo.err") ||
    bad "geographic run failed"
grep -q '"note: DEM <.*geo.tif> is in geographic coordinates' "$T/geo/summary.json" ||
    bad "the note: line is not in summary.json's log"
grep -q '"warning: --set solver.r1=20: solver.r1 = 20 is outside the paper' "$T/geo/summary.json" ||
    bad "the job's warning: line is not in summary.json's log"
[ $fail -eq 0 ] && ok "summary.json: UTC times, host, commit, EPSG 32633, cell counts, largest lakes, log notes"

[ $fail -eq 0 ] && echo "test_outputs: all passed"
finish
