"""accuracy.py - speed against accuracy (make bench): accuracy_vs_time.csv,
.png and .svg in build/bench/.

For each scene and method, points along a sweep of solver.tolerance
(1e-1 .. 1e-7, at the default max_iterations) and of solver.max_iterations
(at the default tolerance); each point is the median wall time (whole
process) of RUNS alternating runs and the error of its answer against the
exact one (judge.py; the answer is the same in every run, which is
checked: the CSV's 'deterministic' column).  A point whose run said a step
did not converge is drawn hollow.  The Pareto front of each method (the
best error for each cost) is drawn as its line.

Scenes (small enough for a sweep; the grid refinement is refine.py's):
  bowl            water, paraboloid closed bowl, 12 cells, 20 mm/h, 3 x 4 h
  two-reservoirs  water, the paper's Fig. 6 at 30 m cells, point source
                  10 m3/s, 4 steps of 12 h (the error adds the volume that
                  crossed the sill before t1 and the level error)
  cone            sand, point source on a flat closed table, one step to
                  the cone of R = 0.4 (docs/MATH.md 2)
  roof            sand, uniform source on the open square table, one step
                  to t = 1 (the steady roof h = gamma d)
  paper-fig2      sand, the paper's Fig. 2 at half resolution to t = 1/3
                  in two steps; no exact answer: the error is the largest
                  of mass error, repose excess and the share of flux over
                  bare gentle ground (judge.sand_residuals)
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402
import judge as J  # noqa: E402

# coarse to fine in the order they run: a budget that runs out still
# leaves points spread over the whole range
TOLS = [1e-1, 1e-3, 1e-5, 1e-7, 1e-2, 1e-4, 1e-6]
if C.QUICK:
    TOLS = [1e-1, 1e-3, 1e-5]
# iteration caps swept at the default tolerance (the defaults: 300 water,
# 20000 sand; full never converges, so it is swept with a cap of FULL_IT)
ALG_ITS = [10, 30, 100] if not C.QUICK else [30]
SAND_ITS = [30, 100, 300, 1000] if not C.QUICK else [100]
FULL_IT = 200 if not C.QUICK else 50
FULL_ITS = [25, 50, 100] if not C.QUICK else [25]

DATA = os.path.join(C.OUT, "dem")


def dem(scene, n=0):
    C.ensure_dir(DATA)
    return C.mkdem(scene, os.path.join(DATA, "%s-%d.tif" % (scene, n)), n)


def two_dem():
    return dem("two-reservoirs", 20)


def sweep(method):
    """(sweep name, value, solver keys) for one method."""
    pts = []
    if method.startswith("direct"):
        return [("default", 0, {})]
    full = method == "full"
    # full never converges: every tolerance runs its cap alike, so two show it
    for t in (TOLS[:2] if full else TOLS):
        s = {"tolerance": t}
        if full:
            s["max_iterations"] = FULL_IT
        pts.append(("tolerance", t, s))
    its = FULL_ITS if full else (ALG_ITS if method == "alg" else SAND_ITS)
    for m in its:
        pts.append(("max_iterations", m, {"max_iterations": m}))
    return pts


def water_job(d, body, method, solver):
    j = {"dem": d, "solver": C.water_solver(method, solver), "output": {"rasters": ["depth"]}}
    j.update(body)
    return j


def sand_job(d, body, form, solver):
    j = {"dem": d, "material": "sand", "repose_angle_deg": 45,
         "solver": dict(solver, formulation=form), "output": {"rasters": ["depth"]}}
    j.update(body)
    return j


def scenes(forms):
    """name -> (methods, job(method, solver), judge(out))."""
    S = {}
    # bowl: 12 cells of 33 m (alg iterates over every cell: docs/MATH.md 3.8)
    nb = 12
    bowl = dem("bowl", nb)
    rate = 20e-3 / 3600
    body = {"boundary": "closed", "sources": [{"shape": "uniform", "rate_m_per_s": rate}],
            "time": {"end": 43200, "step": 14400}}
    wm = C.water_methods()
    S["bowl"] = (wm, lambda m, s, d=bowl, b=body: water_job(d, b, m, s),
                 lambda out, d=bowl: J.water_uniform_closed(out, d, rate))
    # two reservoirs at 30 x 15 cells of 20 m
    two = dem("two-reservoirs", 20)
    body2 = {"boundary": "closed", "time": {"end": 172800, "step": 43200},
             "sources": [{"shape": "disk", "center": [405, 145], "radius_m": 0,
                          "discharge_m3_per_s": 10}]}
    S["two-reservoirs"] = (wm, lambda m, s, d=two, b=body2: water_job(d, b, m, s), None)
    # cone: the table 1 m across, centre cell, R = 0.4 at t = 1
    nc = 21 if C.QUICK else 31
    table = dem("flat-table", nc)
    c = (nc // 2 + 0.5) / nc
    Q = math.pi * 0.4 ** 3 / 3
    body3 = {"boundary": "closed", "time": {"end": 1, "step": 1},
             "sources": [{"shape": "disk", "center": [c, c], "radius_m": 0, "discharge_m3_per_s": Q}]}
    S["cone"] = (forms, lambda m, s, d=table, b=body3: sand_job(d, b, m, s),
                 lambda out, d=table: J.sand_cone(out, d, (c, c), 1.0, Q))
    # roof: the same table, open edges, w = 1 m/s for 1 s
    nr = 21 if C.QUICK else 31
    rt = dem("flat-table", nr)
    body4 = {"boundary": "open", "time": {"end": 1, "step": 1},
             "sources": [{"shape": "uniform", "rate_m_per_s": 1}]}
    S["roof"] = ([f for f in forms if f != "full"], lambda m, s, d=rt, b=body4: sand_job(d, b, m, s),
                 lambda out, d=rt: J.sand_roof(out, d, 1.0, 1.0, 1.0))
    # paper-fig2 at 30 x 30 cells, two steps to t = 1/3
    npf = 20 if C.QUICK else 30
    plat = dem("platform", npf)
    body5 = {"boundary": "open", "time": {"end": 1 / 3, "step": 1 / 6},
             "sources": [{"shape": "disk", "rate_m_per_s": 1, "center": [0.3, 0.5], "radius_m": 0.15}],
             "output": {"rasters": ["depth"]}}
    S["paper-fig2"] = ([f for f in forms if f in ("obstacle", "full", "qvi")],
                       lambda m, s, d=plat, b=body5: sand_job(d, b, m, s),
                       lambda out, d=plat: J.sand_residuals(out, d, 1.0))
    return S


SHARE = {"bowl": 0.2, "two-reservoirs": 0.1, "cone": 0.25, "roof": 0.15, "paper-fig2": 0.3}


def pareto(points):
    """Indices of the points on the front: no other point is both faster
    and at least as accurate."""
    idx = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in idx:
        t, e = points[i]
        if math.isfinite(t) and math.isfinite(e) and e < best:
            front.append(i)
            best = e
    return set(front)


def main():
    budget = C.Budget(float(os.environ.get("ACC_BUDGET", 130 if C.QUICK else 780)))
    cap = 15.0 if C.QUICK else 40.0
    forms = C.formulations()
    S = scenes(forms)
    cases = []
    for name, (methods, job, judge) in S.items():
        for m in methods:
            for sw, val, solver in sweep(m):
                key = "%s-%s-%s-%g" % (name, m, sw, val)
                folder = os.path.join(C.OUT, "runs", "accuracy", key)
                jd = judge
                if jd is None:  # two reservoirs: the exact answer on the method's stencil
                    jd = (lambda out, d=two_dem(), k=C.conn_of(m):
                          J.water_poured(out, d, (405, 145), 10, 300.6, k))
                cases.append({"key": key, "scene": name, "method": m, "sweep": sw, "value": val,
                              "folder": folder, "judge": jd,
                              "run": (lambda f, j=job(m, solver): C.run_job(j, f, timeout=cap * 3))})
    C.log("accuracy: %d points x %d runs, load %s" % (len(cases), C.RUNS, C.load_text()))
    # each scene its share of the budget, the tolerance sweep first (coarse
    # to fine), then the iteration caps, so that a slow machine loses the
    # tightest points, not whole scenes
    # (what a scene leaves unspent goes to the scenes after it)
    names = list(S)
    for k, name in enumerate(names):
        mine = [c for c in cases if c["scene"] == name]
        mine.sort(key=lambda c: (c["sweep"] != "default", c["sweep"] != "tolerance",
                                 c["value"] if c["sweep"] != "tolerance" else TOLS.index(c["value"])))
        rest = sum(SHARE[n] for n in names[k:])
        C.rounds(mine, C.Budget(budget.left() * SHARE[name] / rest), cap)
    rows = []
    for c in cases:
        res = c["results"][-1] if c["results"] else None
        sm = res.summary() if res else None
        it = nc = steps = float("nan")
        if sm:
            it = sm["iterations"]["total"]
            nc = sm["iterations"]["steps_not_converged"]
            steps = sm["steps"]
        its = {r.summary()["iterations"]["total"] for r in c["results"] if r.summary()}
        j = c["judge"](res.out) if (res and sm) else {"error": float("nan")}
        conv = 1 if (res and res.rc == 0 and nc == 0) else 0
        c.update(err=j["error"], conv=conv, it=it, steps=steps, nc=nc, det=int(len(its) <= 1),
                 rc=res.rc if res else "", extra=j)
    # the solver's own error on the cone: distance to the tightest converged run
    for name in ("cone",):
        for m in set(c["method"] for c in cases if c["scene"] == name):
            mine = [c for c in cases if c["scene"] == name and c["method"] == m and c["results"]]
            ref = [c for c in mine if c["sweep"] == "tolerance" and c["conv"]]
            ref = min(ref, key=lambda c: c["value"]) if ref else None
            for c in mine:
                c["solver_err"] = float("nan")
                if ref is not None:
                    import exact
                    import numpy as np
                    a = exact.read_band(os.path.join(c["results"][-1].out, "depth.tif"))
                    b = exact.read_band(os.path.join(ref["results"][-1].out, "depth.tif"))
                    c["solver_err"] = float(np.nanmax(np.abs(a - b))) / c["extra"]["scale"]
                    c["solver_ref"] = ref["value"]
    for name in S:
        for m in set(c["method"] for c in cases if c["scene"] == name):
            mine = [c for c in cases if c["scene"] == name and c["method"] == m and c["status"] == "ok"]
            fr = pareto([(c["wall"], c["err"]) for c in mine])
            for i, c in enumerate(mine):
                c["front"] = int(i in fr)
    header = ["scene", "method", "sweep", "value", "wall_s", "error", "converged", "front",
              "iterations", "steps", "steps_not_converged", "exit", "runs", "wall_spread",
              "deterministic", "solver_error", "peak_rss_kb", "status"]
    rows = []
    for c in cases:
        rows.append([c["scene"], c["method"], c["sweep"], c["value"], c.get("wall", float("nan")),
                     c.get("err", float("nan")), c.get("conv", 0), c.get("front", 0),
                     c.get("it", float("nan")), c.get("steps", float("nan")),
                     c.get("nc", float("nan")), c.get("rc", ""), c.get("nruns", 0),
                     c.get("spread", float("nan")), c.get("det", 1),
                     c.get("solver_err", float("nan")), c.get("rss", float("nan")), c["status"]])
    C.write_csv(os.path.join(C.OUT, "accuracy_vs_time.csv"), header, rows)
    draw()
    if budget.left() > 0 or not C.QUICK:
        stopping(S)
    C.log("accuracy: done, load %s" % C.load_text())


def stopping(S):
    """Which check stops the solver: for a few tolerances, the iterations
    n of the first step, then the same job capped at n - 1, whose warning
    names the checks that still failed there (stopping.csv)."""
    import re
    plan = [("bowl", "alg", [1e-2, 1e-3, 1e-4]), ("cone", "reduced", [1e-2, 1e-3, 1e-4, 1e-5]),
            ("cone", "obstacle", [1e-2, 1e-3, 1e-5])]
    if C.QUICK:
        plan = [("cone", "reduced", [1e-2, 1e-4])]
    rows = []
    for name, m, tols in plan:
        if name not in S or m not in S[name][0]:
            continue
        job = S[name][1]
        for t in tols:
            f = os.path.join(C.OUT, "runs", "stopping", "%s-%s-%g" % (name, m, t))
            res = C.run_job(job(m, {"tolerance": t}), f, timeout=300)
            sm = res.summary()
            if not sm:
                continue
            p = os.path.join(res.out, "series.h5")
            import exact
            n = int(exact.read_series(p, "iterations")[0])
            conv = sm["iterations"]["steps_not_converged"] == 0
            why = ""
            if n > 1:
                r2 = C.run_job(job(m, {"tolerance": t, "max_iterations": n - 1}), f + "-cap", timeout=300)
                for line in r2.log_text().splitlines():
                    if "warning: step 1 " in line and "did not converge" in line:
                        # the checks the warning names, else (a build that does not
                        # name them) its residuals as printed
                        mm = re.search(r"failed: ([^;)]*)", line)
                        why = mm.group(1).strip() if mm else ""
                        if not why or why == "not said":
                            mm = re.search(r"\((.*)\)\s*$", line)
                            why = mm.group(1) if mm else line.split("did not converge", 1)[1]
                        break
            rows.append([name, m, t, n, int(conv), why])
            C.log("stopping: %s %s tolerance %g: %d iterations in step 1; at %d: %s" % (name, m, t, n, n - 1, why))
    C.write_csv(os.path.join(C.OUT, "stopping.csv"),
                ["scene", "method", "tolerance", "iterations_step1", "converged", "still_failing_one_iteration_earlier"],
                rows)


COLOURS = {"direct": "#1b9e77", "direct-8": "#a6761d", "alg": "#d95f02", "reduced": "#7570b3", "obstacle": "#e7298a",
           "full": "#66a61e", "qvi": "#e6ab02"}

TITLES = {"bowl": "bowl (water): max depth error / lake depth",
          "two-reservoirs": "two reservoirs (water): early volume / V_A + level error",
          "cone": "cone on a table (sand): max |h - exact| / H",
          "roof": "square table roof (sand): max |h - exact| / (gamma L/2)",
          "paper-fig2": "paper-fig2 (sand): max(mass, repose excess, bare flux share)"}


def draw(names=None, methods=None):
    """accuracy_vs_time.png/.svg from accuracy_vs_time.csv: the fronts go to
    accuracy_front.dat (one block per scene and method, sorted by time)."""
    rows = C.read_csv(os.path.join(C.OUT, "accuracy_vs_time.csv"))
    names = [n for n in TITLES if any(r["scene"] == n for r in rows)]
    blocks, L = [], []
    with open(os.path.join(C.OUT, "accuracy_front.dat"), "w") as f:
        for n in names:
            for m in COLOURS:
                fr = [r for r in rows if r["scene"] == n and r["method"] == m and r["front"] == "1"]
                if not fr:
                    continue
                fr.sort(key=lambda r: float(r["wall_s"]))
                f.write("# %s %s\n" % (n, m))
                for r in fr:
                    f.write("%s,%s\n" % (r["wall_s"], r["error"]))
                f.write("\n\n")
                blocks.append((n, m))
    gp = os.path.join(C.OUT, "accuracy_vs_time.gp")
    L.append("# accuracy_vs_time.gp - draws accuracy_vs_time.csv (bench/accuracy.py writes both)")
    L.append("set datafile separator ','")
    L.append("set logscale xy")
    L.append("set format y '10^{%L}'")
    L.append("set format x '%g'")
    L.append("set grid")
    L.append("set key bottom left font ',9' spacing 0.9")
    L.append("set xlabel 'wall seconds (median of runs)'")
    L.append("set ylabel 'error'")
    L.append("f(s,m)=(strcol(1) eq s && strcol(2) eq m && strcol(18) eq 'ok')")
    for term, ext in (("pngcairo size 1500,950 font ',10'", "png"), ("svg size 1500,950 font ',10'", "svg")):
        L.append("set terminal %s" % term)
        L.append("set output 'accuracy_vs_time.%s'" % ext)
        L.append("set multiplot layout 2,3 title 'error against wall time (filled: converged; hollow: "
                 "a step did not converge; line: the Pareto front)'")
        for n in names:
            L.append("set title '%s' font ',10'" % TITLES[n])
            ok = [r for r in rows if r["scene"] == n and r["status"] == "ok"]
            if not ok:
                L.append("set xrange [0.01:100]; set yrange [1e-8:1]")
                L.append("set label 1 'nothing measured within the budget' at graph 0.2, graph 0.5")
                L.append("plot NaN notitle")
                L.append("unset label 1; set autoscale")
                continue
            parts = []
            for m in COLOURS:
                if not any(r["scene"] == n and r["method"] == m for r in rows):
                    continue
                col = COLOURS[m]
                if (n, m) in blocks:
                    parts.append("'accuracy_front.dat' index %d using 1:2 with steps lw 2 lc rgb '%s' "
                                 "title '%s'" % (blocks.index((n, m)), col, m))
                parts.append("'accuracy_vs_time.csv' using (f('%s','%s') && $7==1 ? $5 : NaN):6 "
                             "with points pt 7 ps 1.1 lc rgb '%s' %s"
                             % (n, m, col, "notitle" if (n, m) in blocks else "title '%s'" % m))
                parts.append("'accuracy_vs_time.csv' using (f('%s','%s') && $7==0 ? $5 : NaN):6 "
                             "with points pt 6 ps 1.3 lw 1.5 lc rgb '%s' notitle" % (n, m, col))
            if parts:
                L.append("plot " + ", \\\n     ".join(parts))
        L.append("unset multiplot")
    with open(gp, "w") as f:
        f.write("\n".join(L) + "\n")
    if C.gnuplot(gp):
        C.copy_png("accuracy_vs_time")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "draw":
        draw()
    else:
        main()
