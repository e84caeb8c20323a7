"""common.py - what the chart and failure-map scripts share: writing jobs,
running build/repose with a wall clock and the peak memory of the process
(os.wait4), rounds of alternating runs with medians, time budgets, the
CSV files, and gnuplot.

Jobs are written as JSON, which the YAML reader takes as it is (JSON is
YAML's flow style), so no YAML is written by hand.  Every run goes to its
own folder under build/bench/runs/, made by this script and removed only
by it.  Times are the whole process (what a user waits for), measured
outside it; the medians are over rounds that run every case once in turn
(alternating, the order reversed every other round), so that the load of
a shared machine falls on all cases alike.
"""
import csv
import json
import math
import os
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))

BUILD = os.path.abspath(os.environ.get("BUILD", os.path.join(ROOT, "build")))
OUT = os.path.abspath(os.environ.get("BENCH_OUT", os.path.join(BUILD, "bench")))
REPOSE = os.path.join(BUILD, "repose")
MKDEM = os.path.join(BUILD, "mkdem")
MKBENCH = os.path.join(BUILD, "mkbench")
PEAKRSS = os.path.join(BUILD, "peakrss")
QUICK = os.environ.get("BENCH", "") == "quick"
RUNS = max(3, int(os.environ.get("RUNS", "3")))


def log(*a):
    print("bench:", *a, file=sys.stderr, flush=True)


def ensure_dir(d):
    os.makedirs(d, exist_ok=True)
    return d


def fresh_dir(d):
    """An empty folder of ours under OUT (never anything outside it)."""
    d = os.path.abspath(d)
    if not d.startswith(OUT + os.sep):
        raise RuntimeError("refusing to clear %s outside %s" % (d, OUT))
    if os.path.islink(d):
        os.unlink(d)
    elif os.path.isdir(d):
        shutil.rmtree(d)
    os.makedirs(d)
    return d


def mkdem(scene, path, n=0):
    """A scene DEM from tools/mkdem.c (cached by name)."""
    if not os.path.exists(path):
        args = [MKDEM, scene, path + ".part"] + ([str(n)] if n else [])
        subprocess.run(args, check=True)
        os.replace(path + ".part", path)
    return path


def mkbench(kind, n, path):
    if not os.path.exists(path):
        subprocess.run([MKBENCH, kind, str(n), path + ".part"], check=True)
        os.replace(path + ".part", path)
    return path


class Result:
    """One process: exit code, wall seconds, peak resident kB, its folder."""

    def __init__(self, rc, wall, rss_kb, out, log_path, timed_out):
        self.rc, self.wall, self.rss_kb = rc, wall, rss_kb
        self.out, self.log, self.timed_out = out, log_path, timed_out

    def summary(self):
        p = os.path.join(self.out, "summary.json")
        if not os.path.exists(p):
            return None
        with open(p) as f:
            return json.load(f)

    def log_text(self):
        try:
            with open(self.log, errors="replace") as f:
                return f.read()
        except OSError:
            return ""

    def warned(self):
        """Did the run say a step did not converge?"""
        return "did not converge" in self.log_text()


def spawn(args, timeout=None, log_path=None):
    """Run args under tools/peakrss.c (the peak resident set of the command
    itself, not of this interpreter: see there); returns (rc, wall_s,
    peak_rss_kb, timed_out).  On timeout
    the process gets SIGTERM (repose stops at the end of its step), then
    SIGKILL 5 s later."""
    err = open(log_path + ".stderr", "w") if log_path else subprocess.DEVNULL
    report = (log_path or os.path.join(OUT, ".peakrss")) + ".rss"
    if os.path.exists(report):
        os.unlink(report)
    t0 = time.perf_counter()
    p = subprocess.Popen([PEAKRSS, report] + list(args), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
    timed_out = [False]

    def stop():
        timed_out[0] = True
        try:
            p.send_signal(signal.SIGTERM)
            time.sleep(5)
            p.send_signal(signal.SIGKILL)
        except ProcessLookupError:
            pass

    timer = threading.Timer(timeout, stop) if timeout else None
    if timer:
        timer.daemon = True
        timer.start()
    try:
        _, status, _ = os.wait4(p.pid, 0)
    finally:
        if timer:
            timer.cancel()
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if log_path:
        err.close()
    rss = float("nan")
    try:
        with open(report) as f:
            rss = float(f.read().split()[1])
        os.unlink(report)
    except (OSError, IndexError, ValueError):
        pass
    # peakrss exits 128 + N for a child killed by signal N
    return p.returncode, wall, rss, timed_out[0]


def run_job(job, folder, timeout=None, extra=()):
    """Write `job` (a dict) into folder/job.yaml with output.dir folder/out,
    run it, return a Result."""
    fresh_dir(folder)
    job = json.loads(json.dumps(job))
    out = job.setdefault("output", {})
    out["dir"] = os.path.join(folder, "out")
    # the bench times the solvers, not the pictures: no quicklooks, no
    # raster overviews (where the build has these keys)
    for k in ("quicklooks", "overviews"):
        if k not in out and HAS_OUTPUT_KEY.get(k) is None:
            HAS_OUTPUT_KEY[k] = accepts({"output": {k: False}}, sand=False)
        if k not in out and HAS_OUTPUT_KEY[k]:
            out[k] = False
    jp = os.path.join(folder, "job.yaml")
    with open(jp, "w") as f:
        json.dump(job, f, indent=1)
    lp = os.path.join(folder, "run.log")
    rc, wall, rss, to = spawn([REPOSE, "run", jp, "--quiet", "--log", lp] + list(extra), timeout, lp)
    return Result(rc, wall, rss, os.path.join(folder, "out"), lp, to)


HAS_OUTPUT_KEY = {}


def median(xs):
    return statistics.median(xs) if xs else float("nan")


class Budget:
    """Seconds left for one part of the bench; `over` once spent."""

    def __init__(self, seconds):
        self.t_end = time.monotonic() + seconds
        self.seconds = seconds

    def left(self):
        return self.t_end - time.monotonic()

    def over(self):
        return self.left() <= 0


def rounds(cases, budget, cap_s, runs=RUNS):
    """Run every case `runs` times in alternating rounds.  cases: list of
    dicts with 'key', 'run' (a function(folder) -> Result), 'folder', and
    optionally 'predict' (a function -> the seconds a run is expected to
    take, from the cases run before it; over the cap or the budget, the
    case is not started).  A
    case whose first run takes longer than cap_s, or that the budget has no
    room for, is not repeated and is marked ('over_cap' / 'skipped').
    Each case gets 'results' (list of Result), 'wall' (median), 'rss'
    (median), 'status'."""
    for c in cases:
        c["results"], c["status"] = [], "ok"
    committed = 0.0  # the repeats the accepted cases still need
    for r in range(runs):
        order = cases if r % 2 == 0 else list(reversed(cases))
        for c in order:
            if c["status"] != "ok":
                continue
            if r == 0 and budget.left() - committed <= 0:
                c["status"] = "skipped (budget)"
                continue
            if r == 0 and c.get("predict"):
                p = c["predict"]()
                if p > cap_s or p * runs > budget.left() - committed:
                    c["status"] = "skipped (predicted %.0f s)" % p
                    continue
            res = c["run"](c["folder"])
            c["results"].append(res)
            if r > 0:
                committed -= c["results"][0].wall
                continue
            if res.wall > cap_s or res.timed_out:
                c["status"] = "over cap (%.0f s > %.0f s)" % (res.wall, cap_s)
            elif budget.left() - committed < res.wall * (runs - 1):
                c["status"] = "skipped (budget)"
            else:
                committed += res.wall * (runs - 1)
    for c in cases:
        ok = [x for x in c["results"] if not x.timed_out]
        c["wall"] = median([x.wall for x in ok])
        c["rss"] = median([x.rss_kb for x in ok])
        c["nruns"] = len(ok)
        if c["status"] == "ok" and len(ok) < runs:
            c["status"] = "skipped (budget)"
        c["spread"] = (max(x.wall for x in ok) / min(x.wall for x in ok)) if len(ok) > 1 else float("nan")
    return cases


def write_csv(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([fmt(v) for v in r])
    log("wrote", path)


def fmt(v):
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return "%.6g" % v
    return v


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def gnuplot(script_path):
    """Draw: gnuplot SCRIPT (from OUT, so the script's paths are local)."""
    if not shutil.which("gnuplot"):
        log("gnuplot not installed (make deps): %s not drawn" % script_path)
        return False
    r = subprocess.run(["gnuplot", os.path.basename(script_path)], cwd=os.path.dirname(script_path))
    if r.returncode != 0:
        log("gnuplot failed on", script_path)
        return False
    return True


def copy_png(name):
    """build/bench/NAME.png into docs/img/ (the README shows these)."""
    src = os.path.join(OUT, name + ".png")
    if os.path.exists(src):
        dst = ensure_dir(os.path.join(ROOT, "docs", "img"))
        shutil.copyfile(src, os.path.join(dst, name + ".png"))


def load_text():
    try:
        with open("/proc/loadavg") as f:
            return f.read().split()[0]
    except OSError:
        return "?"


def formulations():
    """The sand formulations this build accepts (qvi once it has landed)."""
    out = ["reduced", "obstacle", "full"]
    if accepts({"solver": {"formulation": "qvi"}}):
        out.append("qvi")
    return out


def water_methods():
    """direct and alg, and direct on 8 neighbours once the build has
    solver.connectivity (the method name direct-8 here)."""
    out = ["direct", "alg"]
    if accepts({"solver": {"method": "direct", "connectivity": 8}}, sand=False):
        out.append("direct-8")
    return out


def water_solver(method, extra=None):
    """The solver keys of a water method name of water_methods()."""
    s = dict(extra or {})
    if method == "direct-8":
        s.update(method="direct", connectivity=8)
    else:
        s["method"] = method
    return s


def conn_of(method):
    return 8 if method.endswith("-8") else 4


def accepts(extra, sand=True):
    """Does `repose validate` take a sand (or water) job with these keys?"""
    ensure_dir(OUT)
    job = {"dem": os.path.join(ROOT, "data", "flat-table.tif"), "time": {"end": 1, "step": 1}}
    if sand:
        job.update(material="sand", repose_angle_deg=45)
    for k, v in extra.items():
        job.setdefault(k, {}).update(v) if isinstance(v, dict) else job.__setitem__(k, v)
    p = os.path.join(OUT, ".accepts.yaml")
    with open(p, "w") as f:
        json.dump(job, f)
    r = subprocess.run([REPOSE, "validate", p], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.unlink(p)
    return r.returncode == 0
