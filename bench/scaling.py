"""scaling.py - wall seconds and peak memory against cell count (make
bench): scaling.csv, .png, .svg.

On fractal DEMs from tools/mkbench.c (256^2 .. 4096^2; BENCH=quick to
1024^2), the median of RUNS alternating runs of the whole process:
  fill      repose fill DEM OUT --connectivity 8 (the peers' D8)
  run-1     repose run, direct, 10 mm/h for 24 h in one step
  run-24    the same in 24 steps of 1 h (one snapshot, at the end)
  sand      repose run, sand at 30 degrees from a point source at the
            centre, one step, a pile of R = 16 cells whatever the DEM's
            size (64^2 up; the work a solver restricted to the pile would
            do does not grow with the DEM), max_iterations 2000
A size is started only when the time the smaller ones predict (the last
growth ratio, at least the cell ratio) fits the cap and the budget.
Peak memory is the resident set of the process (tools/peakrss.c).

The peers' figures (bench/peers.csv, from docs/PEERS.md) were measured elsewhere on the same
kind of machine and are drawn as points labelled so; they are not run here.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

SIZES = [256, 512, 1024, 2048, 4096] if not C.QUICK else [256, 512, 1024]
SAND_SIZES = [64, 128, 256, 512, 1024] if not C.QUICK else [64, 128]
SERIES = ["fill", "run-1", "run-24", "sand"]


def sand_form():
    f = C.formulations()
    return "qvi" if "qvi" in f else "obstacle"


def make_case(series, n, dem, form, timeout):
    folder = os.path.join(C.OUT, "runs", "scaling", "%s-%d" % (series, n))
    if series == "fill":
        def run(f):
            C.fresh_dir(f)
            lp = os.path.join(f, "run.log")
            rc, wall, rss, to = C.spawn([C.REPOSE, "fill", dem, os.path.join(f, "out"), "--connectivity", "8"],
                                        timeout=timeout, log_path=lp)
            return C.Result(rc, wall, rss, os.path.join(f, "out"), lp, to)
        return folder, run
    if series in ("run-1", "run-24"):
        job = {"dem": dem, "boundary": "open",
               "sources": [{"shape": "uniform", "rate_mm_per_h": 10}],
               "time": {"end": 86400, "step": 86400 if series == "run-1" else 3600, "output_every": 86400},
               "solver": {"method": "direct"}}
        return folder, (lambda f, j=job: C.run_job(j, f, timeout=timeout))
    gamma = math.tan(math.radians(30))
    R = 16.0
    V = math.pi * gamma * R ** 3 / 3
    job = {"dem": dem, "material": "sand", "repose_angle_deg": 30, "boundary": "open",
           "sources": [{"shape": "disk", "center": [n / 2 + 0.5, n / 2 + 0.5], "radius_m": 0,
                        "discharge_m3_per_s": V}],
           "time": {"end": 1, "step": 1},
           "solver": {"formulation": form, "max_iterations": 2000},
           "output": {"rasters": ["depth"]}}
    return folder, (lambda f, j=job: C.run_job(j, f, timeout=timeout))


def main():
    budget = C.Budget(float(os.environ.get("SCALE_BUDGET", 75 if C.QUICK else 540)))
    cap = 25.0 if C.QUICK else 150.0
    form = sand_form()
    ddir = C.ensure_dir(os.path.join(C.OUT, "dem"))
    cases = []
    by_series = {s: [] for s in SERIES}
    for s in SERIES:
        for n in (SAND_SIZES if s == "sand" else SIZES):
            dem = C.mkbench("fractal", n, os.path.join(ddir, "fractal-%d.tif" % n))
            folder, run = make_case(s, n, dem, form, 2 * cap)
            c = {"key": "%s-%d" % (s, n), "series": s, "n": n, "folder": folder, "run": run}

            def predict(c=c, s=s):
                prev = [x for x in by_series[s] if x["results"] and x["n"] < c["n"]]
                if not prev:
                    return 0.0
                a = prev[-1]
                t = a["results"][0].wall
                # at least the cell ratio; for sand twice that (its iterations
                # grow with the grid: grid_refinement.png)
                ratio = (c["n"] / a["n"]) ** 2 * (2.0 if s == "sand" else 1.0)
                if len(prev) >= 2:
                    b = prev[-2]
                    ratio = max(ratio, a["results"][0].wall / max(b["results"][0].wall, 1e-3))
                return t * ratio
            c["predict"] = predict
            by_series[s].append(c)
            cases.append(c)
    # smallest first within each round, the water series side by side; sand
    # after them on what they leave (at least a quarter of the budget), so
    # that a slow sand solver cannot take the water series' time
    cases.sort(key=lambda c: (c["n"], SERIES.index(c["series"])))
    C.log("scaling: %d cases x %d runs, load %s" % (len(cases), C.RUNS, C.load_text()))
    C.rounds([c for c in cases if c["series"] != "sand"], C.Budget(budget.left() * 0.75), cap)
    C.rounds([c for c in cases if c["series"] == "sand"], budget, cap)
    rows = []
    for c in cases:
        sm = c["results"][-1].summary() if c["results"] else None
        conv = ""
        if sm and "iterations" in sm:
            conv = int(sm["iterations"]["steps_not_converged"] == 0)
        rc = c["results"][-1].rc if c["results"] else ""
        rows.append([c["series"], c["n"], c["n"] * c["n"], c.get("wall", float("nan")),
                     c.get("rss", float("nan")) / 1024.0,
                     c.get("rss", float("nan")) * 1024.0 / (c["n"] * c["n"]),
                     c.get("nruns", 0), c.get("spread", float("nan")), rc, conv,
                     form if c["series"] == "sand" else "", c["status"]])
    rows.sort(key=lambda r: (SERIES.index(r[0]), r[1]))
    C.write_csv(os.path.join(C.OUT, "scaling.csv"),
                ["series", "n", "cells", "wall_s", "peak_rss_mib", "bytes_per_cell", "runs",
                 "wall_spread", "exit", "converged", "formulation", "status"], rows)
    draw()
    C.log("scaling: done, load %s" % C.load_text())


def draw():
    rows = C.read_csv(os.path.join(C.OUT, "scaling.csv"))
    fill = [r for r in rows if r["series"] == "fill" and r["status"] == "ok"]
    # O(N) and O(N log N) through the largest fill point (the smaller ones
    # carry the process's fixed start-up cost)
    if fill:
        n0, t0 = float(fill[-1]["cells"]), float(fill[-1]["wall_s"])
    else:
        n0, t0 = 65536.0, 0.1
    cols = {"fill": "#1b9e77", "run-1": "#d95f02", "run-24": "#7570b3", "sand": "#e7298a"}
    L = ["# scaling.gp - draws scaling.csv and peers.csv (bench/scaling.py writes this)",
         "set datafile separator ','", "set logscale xy", "set grid", "set key top left font ',9'",
         "set xlabel 'cells'", "set format x '10^{%L}'",
         "f(s)=(strcol(1) eq s && strcol(12) eq 'ok')",
         "n0=%g; t0=%g" % (n0, t0)]
    for term, ext in (("pngcairo size 1400,600 font ',10'", "png"), ("svg size 1400,600 font ',10'", "svg")):
        L.append("set terminal %s" % term)
        L.append("set output 'scaling.%s'" % ext)
        L.append("set multiplot layout 1,2 title 'fractal DEMs (tools/mkbench.c): the whole process, "
                 "median of runs; hollow: a step did not converge; x: measured elsewhere'")
        L.append("set title 'wall seconds'")
        L.append("set ylabel 'seconds'")
        parts = []
        for s in SERIES:
            parts.append("'scaling.csv' using (f('%s') ? $3 : NaN):4 with lines lw 2 lc rgb '%s' title '%s'"
                         % (s, cols[s], s))
            parts.append("'' using (f('%s') && strcol(10) ne '0' ? $3 : NaN):4 with points pt 7 lc rgb '%s' notitle"
                         % (s, cols[s]))
            parts.append("'' using (f('%s') && strcol(10) eq '0' ? $3 : NaN):4 with points pt 6 ps 1.3 lc rgb '%s' "
                         "notitle" % (s, cols[s]))
        parts.append("t0*x/n0 with lines dt 2 lc rgb 'gray' title 'O(N)'")
        parts.append("t0*x*log(x)/(n0*log(n0)) with lines dt 3 lc rgb 'black' title 'O(N log N)'")
        parts.append("'peers.csv' using (strcol(3) eq 'seconds' ? $2 : NaN):4:(strcol(1)) with labels "
                     "point pt 2 ps 1.2 lc rgb 'black' offset 0.6,0.4 left font ',7' "
                     "title 'measured elsewhere (peers.csv)'")
        L.append("plot [4e3:3e7] " + ", \\\n     ".join(parts))
        L.append("set title 'peak resident memory'")
        L.append("set ylabel 'MiB'")
        parts = []
        for s in SERIES:
            parts.append("'scaling.csv' using (f('%s') ? $3 : NaN):5 with linespoints lw 2 pt 7 lc rgb '%s' title '%s'"
                         % (s, cols[s], s))
        parts.append("100*x/1048576 with lines dt 2 lc rgb 'gray' title '100 bytes per cell'")
        parts.append("'peers.csv' using (strcol(3) eq 'MiB' ? $2 : NaN):4:(strcol(1)) with labels "
                     "point pt 2 ps 1.2 lc rgb 'black' offset 0.6,0.4 left font ',7' "
                     "title 'measured elsewhere (peers.csv)'")
        L.append("plot [4e3:3e7] " + ", \\\n     ".join(parts))
        L.append("unset multiplot")
    gp = os.path.join(C.OUT, "scaling.gp")
    with open(gp, "w") as f:
        f.write("\n".join(L) + "\n")
    import shutil
    shutil.copyfile(os.path.join(C.HERE, "peers.csv"), os.path.join(C.OUT, "peers.csv"))
    if C.gnuplot(gp):
        C.copy_png("scaling")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "draw":
        draw()
    else:
        main()
