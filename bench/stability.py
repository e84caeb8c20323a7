"""stability.py - the failure map (make stability): method x hard case, each
cell one short run judged automatically; build/bench/stability.csv, .md and
.png.  Exits 1 when a cell is silent-wrong (or failed: a crash or an
internal error), 0 otherwise.

  python3 bench/stability.py [--quick] [--only CASE[,CASE...]]

--quick runs the dozen cells of QUICK (tests/scenes/test_stability_quick.sh,
part of make test).  BENCH_OUT sets the output folder (default build/bench).

Outcome of a cell (the first that applies):
  n/a           the case does not apply to the method (no such parameter)
  refused       the job was refused with a located message (exit 3 or 5)
  caught        NaN/Inf detected (exit 7)
  failed        any other non-zero exit but 4 and 12 (a crash, an internal
                error): a bug
  slow          stopped after its time cap, or right but over 10x the
                method's default case in seconds per cell and step
  reported      the run said a step did not converge (a warning, exit 4 or
                exit 12); its error is listed, whether off or not
  right         converged, no warning, exit 0 and within the case's tolerance
  silent-wrong  converged, exit 0, no warning, and outside the tolerance
                (or no answer at all): a bug to fix

Tolerances come from each exact answer's own scale (stability.md states
them): water 1 % of the exact answer's deepest depth (or of the rain depth
when the exact answer is dry); sand on a pile with a repose kink
max(gamma dx, 2 % H), one cell's rise at repose being what the grid can
resolve at a kink; sand whose exact answer is a uniform layer (or nothing)
2 % of w t.  Water alg on cases without an independent exact answer is
judged against direct on the same job; direct there against its
invariants (mass balance, flat lakes, depth >= 0) to 1e-6.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402
import exact  # noqa: E402
import judge as J  # noqa: E402

W = C.water_methods()
HOUR = 3600.0
RAIN = 20e-3 / HOUR
SAND_CAP = {"full": 100}  # full never converges: its cap (the others: defaults)

DEMS = None


def dem(scene, n=0):
    return C.mkdem(scene, os.path.join(DEMS, "%s-%d.tif" % (scene, n)), n)


class Case:
    """One row: name, group, the methods it applies to, and per method a
    function giving (job, judge, tolerance note)."""

    def __init__(self, name, group, methods, build, what):
        self.name, self.group, self.methods, self.build, self.what = name, group, methods, build, what


# ---- water -----------------------------------------------------------------

def w_bowl(n=12, steps=3, step_h=4.0, rate=RAIN, solver=None):
    d = dem("bowl", n)

    def build(method):
        job = {"dem": d, "boundary": "closed", "sources": [{"shape": "uniform", "rate_m_per_s": rate}],
               "time": {"end": steps * step_h * HOUR, "step": step_h * HOUR},
               "solver": C.water_solver(method, solver), "output": {"rasters": ["depth"]}}
        return job, (lambda out: J.water_uniform_closed(out, d, rate)), 0.01, "1 % of the lake's depth"
    return build


def w_uniform_closed(scene, n, rate=RAIN, steps=3, step_h=4.0):
    d = dem(scene, n)

    def build(method):
        job = {"dem": d, "boundary": "closed", "sources": [{"shape": "uniform", "rate_m_per_s": rate}],
               "time": {"end": steps * step_h * HOUR, "step": step_h * HOUR},
               "solver": C.water_solver(method), "output": {"rasters": ["depth"]}}
        return job, (lambda out: J.water_uniform_closed(out, d, rate)), 0.01, "1 % of the deepest exact depth"
    return build


def w_poured(scene, n, xy, q, steps, step_s, split=None):
    d = dem(scene, n)

    def build(method):
        job = {"dem": d, "boundary": "closed",
               "sources": [{"shape": "disk", "center": list(xy), "radius_m": 0, "discharge_m3_per_s": q}],
               "time": {"end": steps * step_s, "step": step_s},
               "solver": C.water_solver(method), "output": {"rasters": ["depth"]}}
        return job, (lambda out: J.water_poured(out, d, xy, q, split, C.conn_of(method))), 0.01, \
            "1 % of the deepest exact depth"
    return build


def w_runoff(scene, n, rate=RAIN, steps=3, step_h=4.0):
    """Open edges, no depression: the exact answer is dry (fill = h0)."""
    d = dem(scene, n)
    depth = rate * steps * step_h * HOUR

    def build(method):
        job = {"dem": d, "boundary": "open", "sources": [{"shape": "uniform", "rate_m_per_s": rate}],
               "time": {"end": steps * step_h * HOUR, "step": step_h * HOUR},
               "solver": C.water_solver(method), "output": {"rasters": ["depth"]}}

        def jd(out):
            r = J.water_steady_fill(out, d, True, C.conn_of(method))
            if r["scale"] > 1e-6:
                return r
            return {"error": r["error"] / depth, "scale": depth}
        return job, jd, 0.01, "1 % of the rain depth (the exact answer is dry)"
    return build


def w_against_direct(scene, n, rate, steps, step_h, boundary, store):
    """Judged against direct on the same job (alg) or its invariants (direct)."""
    d = dem(scene, n)

    def build(method):
        job = {"dem": d, "boundary": boundary, "sources": [{"shape": "uniform", "rate_m_per_s": rate}],
               "time": {"end": steps * step_h * HOUR, "step": step_h * HOUR},
               "solver": C.water_solver(method), "output": {"rasters": ["depth"]}}
        if method.startswith("direct"):
            def jd(out):
                store[method] = out
                return J.water_invariants(out, d)
            return job, jd, 1e-6, "direct's invariants: mass, flat lakes, depth >= 0, to 1e-6"
        return job, (lambda out: J.water_against(out, store.get("direct", ""))), 0.01, \
            "1 % of direct's deepest depth, snapshot by snapshot"
    return build


def w_solver(key, value):
    return w_bowl(solver={key: value})


# ---- sand ------------------------------------------------------------------

def s_cone(n=21, gamma=1.0, R=0.4, dt_factor=1.0, solver=None, scene="flat-table", flat_support=False,
           xy=None):
    """A point source on the table (closed), one step to the cone of R."""
    d = dem(scene, n)
    g = exact.Grid(d)
    if xy is None:  # the centre of cell (nx / 2, ny / 2) counted from the south-west, as mkdem
        xy = (g.gt[0] + (g.nx // 2 + 0.5) * g.dx, g.gt[3] - g.ny * g.dy + (g.ny // 2 + 0.5) * g.dy)
    elif xy == "cliff":  # 0.3 west of the edge at x = 0.5, as in scene_sand.c
        xy = ((int(0.2 / g.dx) + 0.5) * g.dx, g.gt[3] - g.ny * g.dy + (g.ny // 2 + 0.5) * g.dy)
    V = math.pi * gamma * R ** 3 / 3

    def build(method):
        s = dict(solver or {}, formulation=method)
        if method in SAND_CAP and "max_iterations" not in s:
            s["max_iterations"] = SAND_CAP[method]
        job = {"dem": d, "material": "sand", "repose_angle_deg": math.degrees(math.atan(gamma)),
               "boundary": "closed",
               "sources": [{"shape": "disk", "center": list(xy), "radius_m": 0,
                            "discharge_m3_per_s": V / dt_factor}],
               "time": {"end": dt_factor, "step": dt_factor}, "solver": s, "output": {"rasters": ["depth"]}}

        def jd(out):
            if flat_support:
                r = _cone_on_flat(out, d, xy, gamma, V)
            else:
                r = J.sand_cone(out, d, xy, gamma, V)
            return r
        tol = max(gamma * g.dx / (gamma * R), 0.02)
        return job, jd, tol, "max(gamma dx, 2 %% H) = %.3g H" % tol
    return build


def _cone_on_flat(out, dem_path, xy, gamma, V):
    """The cone on the flat plateau it stands on (its toe short of any
    edge): thickness max(0, H - gamma r), nothing anywhere else."""
    import numpy as np
    h = J._depth(out)
    if h is None:
        return J._nan()
    g = exact.Grid(dem_path)
    flat = np.where(g.valid, 0.0, np.nan)
    ex, _ = exact.cone(g, flat, xy[0], xy[1], gamma, V)
    H = float(np.nanmax(ex))
    e, _ = exact.errors(h, ex)
    return {"error": e / H, "scale": H, "misplaced": float(np.nansum(np.abs(h - ex)) * g.area / V)}


def s_layer(scene, n, boundary, nothing=False, w=1.0):
    d = dem(scene, n)

    def build(method):
        s = {"formulation": method}
        if method in SAND_CAP:
            s["max_iterations"] = SAND_CAP[method]
        job = {"dem": d, "material": "sand", "repose_angle_deg": 45, "boundary": boundary,
               "sources": [{"shape": "uniform", "rate_m_per_s": w}], "time": {"end": 1, "step": 1},
               "solver": s, "output": {"rasters": ["depth"]}}
        if nothing:
            return job, (lambda out: J.sand_nothing_stays(out, w, 1.0)), 0.02, "2 % of w t (nothing stays)"
        return job, (lambda out: J.sand_layer(out, d, w, 1.0)), 0.02, "2 % of w t (a uniform layer)"
    return build


def s_solver(key, value):
    return s_cone(solver={key: value})


def cases(forms):
    S = forms
    alg = ["alg"]
    two_t1 = 51424.0  # V_A / Q at the shipped resolution; the judge computes its own
    direct_store = {}
    L = [
        Case("default", "default", W + S, None, "water: the closed bowl (12 cells, 3 x 4 h); sand: the cone "
             "on a closed table (21 cells, R = 0.4, one step)"),
        Case("r4 = 0", "penalties", alg, w_solver("r4", 0.0), "no anti-swirl term"),
        Case("r4 = 1e-9", "penalties", alg, w_solver("r4", 1e-9), "practically no anti-swirl term"),
    ]
    for k in ("r1", "r2"):
        for f, lab in ((100.0, "x100"), (0.01, "/100")):
            L.append(Case("%s %s" % (k, lab), "penalties", alg + S, None, "%s = 4 %s" % (k, lab)))
            L[-1].key, L[-1].value = k, 4.0 * f
    for f, lab in ((100.0, "x100"), (0.01, "/100")):
        L.append(Case("r3 %s" % lab, "penalties", S, None, "r3 = 4 %s (sand's split p = q)" % lab))
        L[-1].key, L[-1].value = "r3", 4.0 * f
    for t in (0.5, 1.5, 1.9):
        L.append(Case("theta %g" % t, "penalties", alg + S, None, "multiplier step factor"))
        L[-1].key, L[-1].value = "theta", t
    for o in (0.5, 1.9):
        L.append(Case("omega %g" % o, "penalties", alg + S, None, "over-relaxation of the inner solves"))
        L[-1].key, L[-1].value = "omega", o
    L += [
        Case("dt x100", "time step", W + S, None, "the default case's step x100, the same volume per step"),
        Case("dt x0.01", "time step", W + S, None, "the default case's step x0.01, the same volume per step"),
        Case("overflow in one step", "time step", W,
             w_poured("two-reservoirs", 20, (405, 145), 10.0, 1, 2 * two_t1),
             "two reservoirs (30 m cells), one step of 2 t1: the east basin fills and spills"),
        Case("flat DEM", "terrain", W + S, None, "a flat closed DEM under a uniform source"),
        Case("flat-bottomed basin", "terrain", W, w_uniform_closed("flat-basin", 20),
             "a lake over a flat floor (mkdem flat-basin, 20 cells)"),
        Case("1-cell pit", "terrain", W + S, None, "water: a 1 m pit in a flat closed DEM, rain under its "
             "volume; sand: the point source over it"),
        Case("slope 3", "terrain", W + S, None, "a hill of slope 3, open edges: nothing stays"),
        Case("slope 10", "terrain", W + S, None, "a hill of slope 10, open edges: nothing stays"),
        Case("noise +-1 cm", "terrain", W + S, None, "+-1 cm on a 1 % plane (mkdem noisy-plane)"),
        Case("closed box", "terrain", W, w_uniform_closed("plane", 20),
             "the 1 % plane with closed edges: one lake against the low wall"),
        Case("spill chain of 5", "terrain", W,
             w_poured("chain-5", 50, (100, 100), 1.8e6 / (3 * 4 * HOUR), 3, 4 * HOUR),
             "five basins spilling east in turn, point source in the first (mkdem chain-5, 50 cells)"),
        Case("nodata holes", "terrain", W,
             w_against_direct("holes", 20, RAIN, 3, 4.0, "closed", direct_store),
             "the bowl with three 2 x 2 nodata holes (outlets)"),
        Case("gamma 1e-3", "material", S, s_cone(gamma=1e-3), "near water"),
        Case("gamma 3", "material", S, s_cone(gamma=3.0), "near rigid"),
    ]
    pit_store = {1: {}, 3: {}}
    for side in (1, 3):
        L.append(Case("%dx%d pit in 1 %% plane" % (side, side), "known", W,
                      w_against_direct("plane-pit-%d" % side, 0, 5e-3 / HOUR, 2, 2.0, "open", pit_store[side]),
                      "a 1 m pit in a 1 % plane, 20 x 20 cells of 10 m, open, 5 mm/h, 2 x 2 h (issue 11)"))
    for c in ("0.1", "0.3", "1"):
        L.append(Case("cone beside %s m cliff" % c, "known", S,
                      s_cone(n=40, R=0.15, scene="cliff-" + c, flat_support=True, xy="cliff"),
                      "R = 0.15 cone whose toe stops 0.15 short of a %s m cliff (40 cells)" % c))
        L[-1].cliff = True
    L.append(Case("pit 1.6 cells beyond toe", "known", S, None,
                  "a 0.2 m 3 x 3 pit 1.6 cells beyond an R = 0.3 cone's toe (mkdem toe-pit, 41 cells)"))
    L.append(Case("one 200 h step", "known", W, w_bowl(n=40, steps=1, step_h=200.0),
                  "one step of 200 h into the bowl (40 cells, config/bowl.yaml's DEM): one flat lake"))
    L.append(Case("warned step, then converged", "known", W, w_bowl(n=40, steps=12, step_h=1.0),
                  "config/bowl.yaml: the bowl (40 cells) in 12 steps of 1 h, every snapshot judged"))
    return L


def finish_builders(L):
    """Fill in the builders that depend on the method family."""
    for c in L:
        if c.build is not None:
            continue
        if hasattr(c, "key"):
            c.build = {"water": w_solver(c.key, c.value), "sand": s_solver(c.key, c.value)}
        elif c.name == "default":
            c.build = {"water": w_bowl(), "sand": s_cone()}
        elif c.name == "dt x100":
            c.build = {"water": w_bowl(step_h=400.0, rate=RAIN / 100), "sand": s_cone(dt_factor=100.0)}
        elif c.name == "dt x0.01":
            c.build = {"water": w_bowl(step_h=0.04, rate=RAIN * 100), "sand": s_cone(dt_factor=0.01)}
        elif c.name == "flat DEM":
            c.build = {"water": w_uniform_closed("flat-table", 16), "sand": s_layer("flat-table", 21, "closed")}
        elif c.name == "1-cell pit":
            c.build = {"water": w_uniform_closed("flat-pit", 20, rate=0.15e-3 / HOUR),
                       "sand": s_cone(n=20, R=160.0, scene="flat-pit")}
        elif c.name.startswith("slope"):
            sc = "hill-3" if c.name == "slope 3" else "hill-10"
            c.build = {"water": w_runoff(sc, 20), "sand": s_layer(sc, 20, "open", nothing=True)}
        elif c.name == "noise +-1 cm":
            c.build = {"water": w_runoff("noisy-plane", 40), "sand": s_layer("noisy-plane", 40, "closed")}
        elif c.name == "pit 1.6 cells beyond toe":
            c.build = {"sand": s_cone(n=41, R=0.3, scene="toe-pit", flat_support=True)}
        else:
            raise RuntimeError("no builder for " + c.name)
        if not isinstance(c.build, dict):
            pass
    for c in L:
        if not isinstance(c.build, dict):
            c.build = {"water": c.build, "sand": c.build}


# the dozen cells of make test: fast, and across the classes of case
QUICK = [("default", "direct"), ("default", "alg"), ("default", "reduced"), ("overflow in one step", "direct"),
         ("spill chain of 5", "direct"), ("1-cell pit", "direct"), ("nodata holes", "direct"),
         ("one 200 h step", "direct"), ("1x1 pit in 1 % plane", "direct"), ("flat DEM", "reduced"),
         ("gamma 3", "reduced"), ("slope 3", "obstacle")]
# under a sanitizer build (make asan) the one alg cell, a few times slower
# there, is left to the normal build: the point there is memory safety
if "asan" in os.path.basename(C.BUILD):
    QUICK.remove(("default", "alg"))


def classify(res, j, tol, ref_per_cell):
    rc = res.rc
    if res.timed_out:
        return "slow", "stopped at its time cap"
    if rc in (3, 5):
        msg = ""
        for line in res.log_text().splitlines():
            if "error:" in line:
                msg = line.split("error:", 1)[1].strip()
                if ".yaml:" in msg:  # drop the job's path: keep line:col: key: what
                    msg = msg.split(".yaml:", 1)[1]
                break
        return "refused", msg[:160]
    if rc == 7:
        return "caught", ""
    if rc not in (0, 4, 12):
        return "failed", "exit %s" % rc
    said = rc in (4, 12) or res.warned()
    err = j.get("error", float("nan"))
    if said:
        return "reported", ("within tolerance" if err <= tol else "")
    if not (err <= tol):
        return "silent-wrong", ""
    sm = res.summary() or {}
    cells = (sm.get("grid", {}).get("nx", 1) * sm.get("grid", {}).get("ny", 1)) * max(sm.get("steps", 1), 1)
    if ref_per_cell and res.wall / cells > 10 * ref_per_cell:
        return "slow", "%.0fx the default's seconds per cell-step" % (res.wall / cells / ref_per_cell)
    return "right", ""


COLOURS = {"right": "#4daf4a", "reported": "#ffd92f", "caught": "#80b1d3", "refused": "#bebada",
           "slow": "#fdb462", "silent-wrong": "#e41a1c", "failed": "#000000", "n/a": "#f0f0f0"}


def main(argv):
    global DEMS
    quick = "--quick" in argv
    only = None
    if "--only" in argv:
        only = set(argv[argv.index("--only") + 1].split(","))
    C.ensure_dir(C.OUT)
    DEMS = C.ensure_dir(os.path.join(C.OUT, "dem"))
    forms = C.formulations()
    methods = W + forms
    L = cases(forms)
    finish_builders(L)
    if only:
        L = [c for c in L if c.name in only or c.name == "default"]
    rows, ref = [], {}
    t0 = C.time.monotonic()
    C.log("stability: %d cases x %d methods%s, load %s" % (len(L), len(methods), " (quick)" if quick else "",
                                                         C.load_text()))
    for c in L:
        for m in methods:
            if quick and (c.name, m) not in QUICK:
                continue
            if m not in c.methods:
                rows.append([c.name, c.group, m, "n/a", "", "", "", "", "", "", "", ""])
                continue
            fam = "water" if m in W else "sand"
            job, jd, tol, tol_note = c.build[fam](m)
            folder = os.path.join(C.OUT, "runs", "stability", "%s-%s" % (_slug(c.name), m))
            cap = 600.0 if not quick else 60.0
            if m in ref:
                cap = min(cap, max(30.0, 40 * ref[m][1]))
            res = C.run_job(job, folder, timeout=cap)
            sm = res.summary()
            j = jd(res.out) if sm else {"error": float("nan")}
            if c.name == "default" and sm:
                cells = sm["grid"]["nx"] * sm["grid"]["ny"] * max(sm["steps"], 1)
                ref[m] = (res.wall / cells, res.wall)
            outcome, note = classify(res, j, tol, ref.get(m, (None,))[0] if c.name != "default" else None)
            its = sm["iterations"]["total"] if sm else ""
            nsteps = sm["steps"] if sm else ""
            extra = ""
            if c.name == "warned step, then converged" and sm:
                extra = _converged_but_wrong(res, job, tol)
                note = (note + "; " if note else "") + extra
            rows.append([c.name, c.group, m, outcome, j.get("error", float("nan")), tol, its, nsteps,
                         res.wall, res.rc, tol_note, note])
            C.log("  %-28s %-9s %-13s error %-10s tol %.3g  %5.1f s  exit %s %s"
                  % (c.name, m, outcome, "%.3g" % j.get("error", float("nan")), tol, res.wall, res.rc, note))
    header = ["case", "group", "method", "outcome", "error", "tolerance", "iterations", "steps", "wall_s",
              "exit", "tolerance_from", "note"]
    C.write_csv(os.path.join(C.OUT, "stability.csv"), header, rows)
    write_md(rows, methods, L, quick, C.time.monotonic() - t0)
    draw(rows, methods, [c.name for c in L])
    bad = [r for r in rows if r[3] in ("silent-wrong", "failed")]
    for r in bad:
        C.log("%s: %s / %s (error %s, exit %s)" % (r[3].upper(), r[0], r[2], C.fmt(r[4]), r[9]))
    C.log("stability: %d cells, %d silent-wrong, %d failed, %.0f s" % (
        sum(1 for r in rows if r[3] != "n/a"), sum(1 for r in rows if r[3] == "silent-wrong"),
        sum(1 for r in rows if r[3] == "failed"), C.time.monotonic() - t0))
    if quick:  # one case per cell, in the test runner's closing format
        n = sum(1 for r in rows if r[3] != "n/a")
        print("cases: %d passed, %d failed, 0 skipped" % (n - len(bad), len(bad)))
    return 1 if bad else 0


def _converged_but_wrong(res, job, tol):
    """Steps that reported convergence while their snapshot is wrong."""
    import numpy as np
    warned = set()
    for line in res.log_text().splitlines():
        if "warning: step" in line and "did not converge" in line:
            try:
                warned.add(int(line.split("warning: step", 1)[1].split()[0]))
            except ValueError:
                pass
    g = exact.Grid(job["dem"])
    d = exact.read_series(os.path.join(res.out, "series.h5"), "depth")
    t = exact.read_series(os.path.join(res.out, "series.h5"), "time")
    rate = job["sources"][0]["rate_m_per_s"]
    area_all = float(g.valid.sum()) * g.area
    bad = []
    for k in range(d.shape[0]):
        H = exact.level_for(g.z, g.valid, rate * t[k] * area_all, g.area)
        ex = np.where(g.valid, np.maximum(H - g.z, 0.0), np.nan)
        e, _ = exact.errors(d[k], ex)
        if e / np.nanmax(ex) > tol and (k + 1) not in warned:
            bad.append(k + 1)
    return "steps warned: %s; converged but wrong: %s" % (sorted(warned) or "none", bad or "none")


def _slug(s):
    return "".join(ch if ch.isalnum() else "-" for ch in s).strip("-")


def write_md(rows, methods, L, quick, seconds):
    cells = {(r[0], r[2]): r for r in rows}
    out = []
    out.append("# The failure map%s" % (" (quick: the cells of make test)" if quick else ""))
    out.append("")
    out.append("Written by `bench/stability.py` (`make stability`); each cell is one run of `build/repose`, "
               "judged automatically. %d cells in %.0f s; load average at the end %s." % (
                   sum(1 for r in rows if r[3] != "n/a"), seconds, C.load_text()))
    out.append("")
    out.append("Outcomes: **right** (converged, exit 0, no warning, within tolerance), **reported** (said a "
               "step did not converge: warning, exit 4 or 12), **caught** (NaN/Inf, exit 7), **refused** (a "
               "job or input error with a located message, exit 3 or 5), **slow** (stopped at its cap, or "
               "right but over 10x the method's default case per cell and step), **silent-wrong** "
               "(converged, exit 0, no warning, outside the tolerance), **failed** (another exit: a crash). "
               "Each cell: outcome, error in units of the case's scale (tolerance in brackets), outer "
               "iterations, seconds.")
    out.append("")
    out.append("| case | " + " | ".join(methods) + " |")
    out.append("|---|" + "---|" * len(methods))
    names = []
    for r in rows:
        if r[0] not in names:
            names.append(r[0])
    for n in names:
        line = "| %s |" % n
        for m in methods:
            r = cells.get((n, m))
            if r is None:
                line += " |"
            elif r[3] == "n/a":
                line += " n/a |"
            elif r[3] in ("refused", "failed") or r[4] == "" or (isinstance(r[4], float) and math.isnan(r[4])):
                line += " **%s** (exit %s) |" % (r[3], r[9])
            else:
                line += " **%s** %.3g (%.3g), %s it, %.1f s |" % (r[3], r[4], r[5], r[6], r[8])
        out.append(line)
    out.append("")
    out.append("## Cases and tolerances")
    out.append("")
    out.append("| case | what | tolerance from |")
    out.append("|---|---|---|")
    for c in L:
        if c.name not in names:
            continue
        notes = sorted({r[10] for r in rows if r[0] == c.name and r[10]})
        out.append("| %s | %s | %s |" % (c.name, c.what, "; ".join(notes)))
    out.append("")
    notes = [r for r in rows if r[11]]
    if notes:
        out.append("## Notes")
        out.append("")
        for r in notes:
            out.append("- %s / %s: %s" % (r[0], r[2], r[11]))
        out.append("")
    with open(os.path.join(C.OUT, "stability.md"), "w") as f:
        f.write("\n".join(out))
    C.log("wrote", os.path.join(C.OUT, "stability.md"))


def draw(rows, methods, names):
    classes = list(COLOURS)
    names = [n for n in names if any(r[0] == n for r in rows)]
    dat = os.path.join(C.OUT, "stability.dat")
    with open(dat, "w") as f:
        for r in rows:
            if r[0] not in names:
                continue
            i = methods.index(r[2])
            j = len(names) - 1 - names.index(r[0])
            f.write("%d %d %d \"%s\" %d\n" % (i, j, classes.index(r[3]), r[3], int(COLOURS[r[3]][1:], 16)))
    h = max(300, 26 * len(names) + 120)
    L = ["# stability.gp - draws stability.dat (bench/stability.py writes both from stability.csv)",
         "set xrange [-0.5:%g]; set yrange [-0.5:%g]" % (len(methods) - 0.5, len(names) - 0.5),
         "set xtics (%s) font ',10'" % ", ".join("'%s' %d" % (m, i) for i, m in enumerate(methods)),
         "set ytics (%s) font ',9'" % ", ".join("'%s' %d" % (n.replace('%', '%%'), len(names) - 1 - k) for k, n in enumerate(names)),
         "set x2tics (%s) font ',10'" % ", ".join("'%s' %d" % (m, i) for i, m in enumerate(methods)),
         "unset key", "set tics scale 0", "set lmargin 26",
         "set title 'failure map: method x hard case (make stability)'"]
    for term, ext in (("pngcairo size 900,%d font ',10'" % h, "png"), ("svg size 900,%d font ',10'" % h, "svg")):
        L.append("set terminal %s" % term)
        L.append("set output 'stability.%s'" % ext)
        L.append("plot 'stability.dat' using 1:2:(0.5):(0.5):5 with boxxyerror fs solid 1.0 noborder "
                 "lc rgb variable, '' using 1:2:4 with labels font ',8' tc rgb '#202020'")
    gp = os.path.join(C.OUT, "stability.gp")
    with open(gp, "w") as f:
        f.write("\n".join(L) + "\n")
    if C.gnuplot(gp) and os.path.abspath(C.OUT) == os.path.abspath(os.path.join(C.BUILD, "bench")):
        C.copy_png("stability")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
