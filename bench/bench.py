"""bench.py - make bench: the three charts of bench/README.md, each from its
CSV, as PNG and SVG in build/bench/, the PNGs copied to docs/img/.

  BENCH=quick  smaller sweeps and sizes (within 5 minutes)
  RUNS=N       runs per timed point (at least 3; default 3)

The whole run keeps to a time budget (21 minutes, leaving make bench's
30 the 7 of bench/water_scale.sh; 4.5 quick): each part has
its share, and a point that does not fit is listed in its CSV as skipped,
never silently dropped.  noise.md says how noisy the machine was: the
spread (slowest / fastest) of the runs behind each median, and the load.
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402


def main():
    t0 = time.monotonic()
    C.ensure_dir(C.OUT)
    load0 = C.load_text()
    # make bench runs bench/water_scale.sh (about 7 minutes) after this
    total = float(os.environ.get("BENCH_BUDGET", 270 if C.QUICK else 1260))
    # shares of the budget (the remainder is for the DEMs and the judges)
    parts = [("accuracy", "ACC_BUDGET", 0.42), ("refine", "REF_BUDGET", 0.19), ("scaling", "SCALE_BUDGET", 0.30)]
    C.log("make bench%s: budget %.0f s, %d runs per point, load %s" % (
        " (quick)" if C.QUICK else "", total, C.RUNS, load0))
    for name, env, share in parts:
        left = total - (time.monotonic() - t0)
        os.environ[env] = "%.0f" % max(10.0, min(share * total, left - 20))
        mod = __import__(name)
        mod.main()
    noise(load0, time.monotonic() - t0)
    C.log("make bench: %.0f s" % (time.monotonic() - t0))


def noise(load0, seconds):
    out = ["# How noisy the machine was during make bench", "",
           "Load average (1 min) at the start %s, at the end %s; %.0f s in all%s." % (
               load0, C.load_text(), seconds, " (BENCH=quick)" if C.QUICK else ""),
           "", "| chart | timed points | median spread | worst spread |", "|---|---|---|---|"]
    for csvname, col in (("accuracy_vs_time.csv", "wall_spread"), ("scaling.csv", "wall_spread")):
        p = os.path.join(C.OUT, csvname)
        if not os.path.exists(p):
            continue
        sp = sorted(float(r[col]) for r in C.read_csv(p) if r[col] not in ("", "nan"))
        if sp:
            out.append("| %s | %d | %.2f | %.2f |" % (csvname, len(sp), C.median(sp), sp[-1]))
    out += ["", "Spread: the slowest of a point's runs over its fastest (1.00 = identical). The points are "
            "medians of alternating runs (every point once per round, the order reversed every other round)."]
    with open(os.path.join(C.OUT, "noise.md"), "w") as f:
        f.write("\n".join(out) + "\n")
    C.log("wrote", os.path.join(C.OUT, "noise.md"))


if __name__ == "__main__":
    main()
