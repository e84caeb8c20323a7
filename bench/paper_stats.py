#!/usr/bin/env python3
"""bench/paper_stats.py - what a paper scene's final pile looks like, by
region of its support (bench/sand.sh writes it into sand_paper_regions.csv).

Usage: paper_stats.py SUPPORT.asc DEPTH.asc {platform|ridge} CASE BUILD
(ESRI ASCII grids, as gdal_translate -of AAIGrid writes them; depth is the
pile thickness h - h0).  Prints one CSV row:

  case,build,region,cells,cells_covered_pct,volume_m3,max_depth_m

for each region of the support (tools/mkdem.c): platform: plateau
(x < 0.45), terrace (0.45 < x < 0.7), flank (x > 0.7, h0 > 0), floor;
ridge: west floor, west flank, east flank, east floor (floor where
h0 = 0.05).  Then a row `step_buried`: for platform, the percentage of the
rows in which the 0.1 m step is buried (the terrace's sand at the step
stands within gamma dx of the plateau's edge, gamma = 1, so no face of the
step is steeper than the angle of repose).  "Covered" means more than
1e-3 m of sand.
"""
import sys


def read_asc(path):
    head, rows = {}, []
    with open(path) as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0][0].isalpha() and len(parts) == 2 and not rows:
                head[parts[0].lower()] = float(parts[1])
                continue
            rows.append([float(v) for v in parts])
    return head, rows  # rows north first


def main():
    sup_path, dep_path, kind, case, build = sys.argv[1:6]
    hs, h0 = read_asc(sup_path)
    hd, dep = read_asc(dep_path)
    ny, nx = len(h0), len(h0[0])
    dx = hs.get("cellsize", 1.0 / nx)
    nodata = hd.get("nodata_value", None)
    thr = 1e-3
    regions = {}

    def region(i, j):
        x = (i + 0.5) * dx
        z = h0[j][i]
        if kind == "platform":
            if x < 0.45:
                return "plateau"
            if x < 0.7:
                return "terrace"
            return "flank" if z > 1e-9 else "floor"
        if z <= 0.05 + 1e-9:
            return "west floor" if x < 0.5 else "east floor"
        return "west flank" if x < 0.5 else "east flank"

    for j in range(ny):
        for i in range(nx):
            d = dep[j][i]
            if nodata is not None and d == nodata:
                d = 0.0
            r = regions.setdefault(region(i, j), [0, 0, 0.0, 0.0])
            r[0] += 1
            r[1] += d > thr
            r[2] += d * dx * dx
            r[3] = max(r[3], d)
    for name, (n, cov, vol, mx) in regions.items():
        print("%s,%s,%s,%d,%.1f,%.5f,%.4f" % (case, build, name, n, 100.0 * cov / n, vol, mx))
    if kind == "platform":
        buried = 0
        for j in range(ny):
            i = int(0.45 / dx)  # the first terrace cell
            top = h0[j][i - 1]
            terrace = h0[j][i] + dep[j][i]
            buried += top - terrace <= 1.0 * dx + 1e-9
        print("%s,%s,step_buried,%d,%.1f,," % (case, build, ny, 100.0 * buried / ny))


if __name__ == "__main__":
    main()
