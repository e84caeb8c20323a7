"""refine.py - grid refinement (make bench): grid_refinement.csv, .png, .svg.

Per method, the error against the exact answer and the outer iterations
per step against the cells across (21, 41, 81, 161, 321, ...; a size is run
while the time the last two sizes predict for it fits the cap and the
budget).  The observed order between two sizes is log(e1/e2)/log(n2/n1);
iterations per step that stay flat mean a solver whose work per cell does
not grow with the grid (multigrid-class), growing ones mean it does.

  water (direct, alg): the closed bowl, 20 mm/h, 3 steps of 4 h
                       (judge.water_uniform_closed)
  sand (reduced, obstacle, full, qvi): the cone, one step (judge.sand_cone);
                       full is capped at FULL_IT iterations (it does not
                       converge: its error at the cap is the point)
  sand roof (reduced): the open square table, one step to t = 1
                       (judge.sand_roof: the edge of the DEM, issue 11)

Error and iteration counts are deterministic (the accuracy sweep's three
rounds check it: its 'deterministic' column), so each size runs once;
times are not charted here.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import accuracy as A  # noqa: E402
import common as C  # noqa: E402
import judge as J  # noqa: E402

SIZES = [21, 41, 81, 161, 321, 641] if not C.QUICK else [21, 41, 81]
FULL_IT = 200 if not C.QUICK else 50


def series(forms):
    """(label, method, job(n) -> (job dict, judge))."""
    out = []
    rate = 20e-3 / 3600

    def bowl(method):
        def make(n):
            d = A.dem("bowl", n)
            body = {"boundary": "closed", "sources": [{"shape": "uniform", "rate_m_per_s": rate}],
                    "time": {"end": 43200, "step": 14400}}
            return A.water_job(d, body, method, {}), (lambda o: J.water_uniform_closed(o, d, rate))
        return make

    def cone(form):
        def make(n):
            d = A.dem("flat-table", n)
            c = (n // 2 + 0.5) / n
            Q = math.pi * 0.4 ** 3 / 3
            body = {"boundary": "closed", "time": {"end": 1, "step": 1},
                    "sources": [{"shape": "disk", "center": [c, c], "radius_m": 0,
                                 "discharge_m3_per_s": Q}]}
            solver = {"max_iterations": FULL_IT} if form == "full" else {}
            return A.sand_job(d, body, form, solver), (lambda o: J.sand_cone(o, d, (c, c), 1.0, Q))
        return make

    def roof(form):
        def make(n):
            d = A.dem("flat-table", n)
            body = {"boundary": "open", "time": {"end": 1, "step": 1},
                    "sources": [{"shape": "uniform", "rate_m_per_s": 1}]}
            return A.sand_job(d, body, form, {}), (lambda o: J.sand_roof(o, d, 1.0, 1.0, 1.0))
        return make

    out.append(("bowl direct", "direct", bowl("direct")))
    out.append(("bowl alg", "alg", bowl("alg")))
    for f in forms:
        out.append(("cone " + f, f, cone(f)))
    out.append(("roof reduced", "reduced", roof("reduced")))
    return out


def main():
    budget = C.Budget(float(os.environ.get("REF_BUDGET", 60 if C.QUICK else 330)))
    cap = 20.0 if C.QUICK else 90.0
    S = series(C.formulations())
    rows = []
    C.log("refine: %d series, load %s" % (len(S), C.load_text()))
    for k, (label, method, make) in enumerate(S):
        # an equal share of what is left: what a series leaves unspent goes on
        b = C.Budget(budget.left() / (len(S) - k))
        times, errs = [], []
        for n in SIZES:
            status = "ok"
            if len(times) >= 2:
                pred = times[-1] * max(times[-1] / max(times[-2], 1e-3), 4.0)
            elif times:
                pred = times[-1] * 8.0
            else:
                pred = 0.0
            if pred > cap or pred > b.left():
                rows.append([label, method, n, "nan", "nan", "nan", "nan", "nan", "", "",
                             "skipped (predicted %.0f s)" % pred])
                continue
            job, jd = make(n)
            res = C.run_job(job, os.path.join(C.OUT, "runs", "refine", "%s-%d" % (label.replace(" ", "-"), n)),
                            timeout=cap * 2)
            times.append(res.wall)
            sm = res.summary()
            if not sm:
                rows.append([label, method, n, "nan", "nan", "nan", res.wall, "nan", res.rc, "",
                             "no output (exit %s)" % res.rc])
                continue
            steps = sm["steps"]
            it = sm["iterations"]["total"] / steps
            nc = sm["iterations"]["steps_not_converged"]
            e = jd(res.out)["error"]
            order = "nan"
            if errs and errs[-1][1] > 0 and e > 0:
                order = math.log(errs[-1][1] / e) / math.log(n / errs[-1][0])
            errs.append((n, e))
            rows.append([label, method, n, e, order, it, res.wall, res.rss_kb, res.rc, int(nc == 0 and res.rc == 0),
                         status])
    C.write_csv(os.path.join(C.OUT, "grid_refinement.csv"),
                ["series", "method", "cells_across", "error", "observed_order", "iterations_per_step",
                 "wall_s_single_run", "peak_rss_kb", "exit", "converged", "status"], rows)
    draw()
    C.log("refine: done, load %s" % C.load_text())


def draw():
    rows = C.read_csv(os.path.join(C.OUT, "grid_refinement.csv"))
    labels = []
    for r in rows:
        if r["series"] not in labels:
            labels.append(r["series"])
    # the last observed order of each series, for its key
    title = {}
    for lab in labels:
        ords = [r["observed_order"] for r in rows if r["series"] == lab and r["observed_order"] not in ("", "nan")]
        title[lab] = lab + ("  (order %.2f)" % float(ords[-1]) if ords else "")
    cols = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"]
    L = ["# grid_refinement.gp - draws grid_refinement.csv (bench/refine.py writes both)",
         "set datafile separator ','", "set logscale xy", "set grid", "set format y '10^{%L}'",
         "set key top right font ',9'", "set xlabel 'cells across'",
         "f(s)=(strcol(1) eq s && strcol(11) eq 'ok')"]
    for term, ext in (("pngcairo size 1400,560 font ',10'", "png"), ("svg size 1400,560 font ',10'", "svg")):
        L.append("set terminal %s" % term)
        L.append("set output 'grid_refinement.%s'" % ext)
        L.append("set multiplot layout 1,2 title 'grid refinement (filled: converged; hollow: not)'")
        L.append("set title 'error against the exact answer (dashed: order 1 and 2)'")
        L.append("set ylabel 'error'")
        L.append("set xrange [15:%d]" % (max([int(r["cells_across"]) for r in rows] + [100]) * 1.3))
        parts = []
        for i, lab in enumerate(labels):
            c = cols[i % len(cols)]
            parts.append("'grid_refinement.csv' using (f('%s') ? $3 : NaN):4 with lines lw 2 lc rgb '%s' title '%s'"
                         % (lab, c, title[lab]))
            parts.append("'' using (f('%s') && $10==1 ? $3 : NaN):4 with points pt 7 lc rgb '%s' notitle" % (lab, c))
            parts.append("'' using (f('%s') && $10==0 ? $3 : NaN):4 with points pt 6 ps 1.3 lc rgb '%s' notitle"
                         % (lab, c))
        parts.append("0.3*21/x with lines dt 2 lc rgb 'gray' notitle")
        parts.append("0.3*(21/x)**2 with lines dt 3 lc rgb 'gray' notitle")
        L.append("plot " + ", \\\n     ".join(parts))
        L.append("set title 'outer iterations per step (dashed: flat and proportional to n)'")
        L.append("set ylabel 'iterations per step'")
        L.append("set format y '%g'")
        parts = []
        for i, lab in enumerate(labels):
            c = cols[i % len(cols)]
            parts.append("'grid_refinement.csv' using (f('%s') ? $3 : NaN):($6 > 0 ? $6 : NaN) with linespoints "
                         "lw 2 pt 7 lc rgb '%s' title '%s'" % (lab, c, lab))
        parts.append("100 with lines dt 2 lc rgb 'gray' notitle")
        parts.append("100*x/21 with lines dt 3 lc rgb 'gray' notitle")
        L.append("plot " + ", \\\n     ".join(parts))
        L.append("set format y '10^{%L}'")
        L.append("unset multiplot")
    gp = os.path.join(C.OUT, "grid_refinement.gp")
    with open(gp, "w") as f:
        f.write("\n".join(L) + "\n")
    if C.gnuplot(gp):
        C.copy_png("grid_refinement")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "draw":
        draw()
    else:
        main()
