"""judge.py - error measures of a finished run against its exact answer
(tools/exact.py), shared by the charts (accuracy.py, refine.py) and the
failure map (stability.py).  Each judge reads the run's rasters and
series.h5 through GDAL and returns a dict with at least 'error' (in units
of the answer's own scale, stated per judge) and 'scale' (that scale, in
metres); NaN when the run wrote no output.

Water judges compare every snapshot of series.h5 (output_every = step), so
a step that reported convergence while carrying an earlier step's error is
seen; sand judges compare the final depth.tif (one step: docs/MATH.md 2 says one
implicit step of any dt is exact).
"""
import os

import numpy as np

import exact

NAN = float("nan")


def _snapshots(out):
    p = os.path.join(out, "series.h5")
    if not os.path.exists(p):
        return None, None
    d = exact.read_series(p, "depth")
    t = exact.read_series(p, "time")
    d[~np.isfinite(d)] = np.nan
    return d, t


def _nan(**kw):
    r = {"error": NAN, "scale": NAN}
    r.update(kw)
    return r


def water_uniform_closed(out, dem, rate_m_per_s):
    """Uniform rain on a closed DEM that is one basin: at every snapshot
    the lake level H solves the discrete volume (exact.level_for).  Error:
    the largest |depth - (H - h0)^+| over cells and snapshots, relative to
    the deepest exact depth of that snapshot."""
    g = exact.Grid(dem)
    d, t = _snapshots(out)
    if d is None:
        return _nan()
    area_all = float(g.valid.sum()) * g.area
    worst, scale = 0.0, 0.0
    for k in range(d.shape[0]):
        H = exact.level_for(g.z, g.valid, rate_m_per_s * t[k] * area_all, g.area)
        ex = np.where(g.valid, np.maximum(H - g.z, 0.0), np.nan)
        s = float(np.nanmax(ex))
        e, _ = exact.errors(d[k], ex)
        worst = max(worst, e / s if s > 0 else e)
        scale = max(scale, s)
    return {"error": worst, "scale": scale}


def water_poured(out, dem, src_xy, q, split_x=None, conn=4):
    """A point source of q m3/s on a closed DEM: at every snapshot the exact
    state after pouring q t (exact.pour, on conn neighbours).  Error: the largest |depth -
    exact| over cells and snapshots relative to the deepest exact depth;
    with split_x (the two reservoirs' sill), plus the volume found west of
    it before t1 = V_A / q (it crossed the sill early) relative to V_A."""
    g = exact.Grid(dem)
    d, t = _snapshots(out)
    if d is None:
        return _nan()
    src = g.cell_at(*src_xy)
    scale, early, va = 0.0, 0.0, NAN
    if split_x is not None:
        west = g.x < split_x
        # V_A: what the east basin holds when water first reaches the west
        lo, hi = 0.0, float(np.nansum(np.nanmax(g.z) - g.z[g.valid])) * g.area
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            s = exact.pour(g.z, g.valid, src, mid, g.area, conn=conn)
            if np.nansum((s - g.z)[west & g.valid]) > 0:
                hi = mid
            else:
                lo = mid
        va = lo
    level_err = 0.0
    for k in range(d.shape[0]):
        s = exact.pour(g.z, g.valid, src, q * t[k], g.area, conn=conn)
        ex = np.where(g.valid, s - g.z, np.nan)
        sc = float(np.nanmax(ex))
        e, _ = exact.errors(d[k], ex)
        level_err = max(level_err, e / sc if sc > 0 else e)
        scale = max(scale, sc)
        if split_x is not None and q * t[k] < va * (1 - 1e-9):
            early = max(early, float(np.nansum(np.where(west & g.valid, d[k], 0.0))) * g.area)
    if split_x is None:
        return {"error": level_err, "scale": scale}
    return {"error": early / va + level_err, "scale": scale, "early_m3": early, "v_a_m3": va,
            "level_error": level_err}


def water_steady_fill(out, dem, open_edges=True, conn=4):
    """Rain long enough that every depression is full and the rest runs off:
    the final depth is the Priority-Flood fill minus h0 (exact.fill).
    Error: max |depth - fill depth| relative to the deepest filled depth
    (or in metres when nothing fills)."""
    g = exact.Grid(dem)
    d, t = _snapshots(out)
    if d is None:
        return _nan()
    ex = np.where(g.valid, exact.fill(g.z, g.valid, open_edges, conn) - g.z, np.nan)
    sc = float(np.nanmax(ex))
    e, _ = exact.errors(d[-1], ex)
    return {"error": e / sc if sc > 1e-6 else e, "scale": sc}


def water_against(out, ref_out):
    """Against another run's snapshots (alg against direct on the same job):
    the largest |depth - reference| over cells and snapshots relative to the
    reference's deepest depth."""
    d, _ = _snapshots(out)
    r, _ = _snapshots(ref_out)
    if d is None or r is None or d.shape != r.shape:
        return _nan()
    sc = float(np.nanmax(r))
    e, _ = exact.errors(d, r)
    return {"error": e / sc if sc > 0 else e, "scale": sc}


def water_invariants(out, dem, rate=None):
    """No exact answer: mass balance (series.h5 mass_error), depth >= 0 and
    each lake flat (one level per 4-connected wet region).  Error: the
    largest of |mass error| and the level spread of a lake relative to its
    depth."""
    p = os.path.join(out, "series.h5")
    if not os.path.exists(p):
        return _nan()
    me = float(np.nanmax(np.abs(exact.read_series(p, "mass_error"))))
    g = exact.Grid(dem)
    d, _ = _snapshots(out)
    last = d[-1]
    spread = 0.0
    wet = np.nan_to_num(last) > 1e-3
    lab = _label(wet)
    for k in range(1, int(lab.max()) + 1):
        m = lab == k
        s = last[m] + g.z[m]
        spread = max(spread, float((s.max() - s.min()) / max(last[m].max(), 1e-9)))
    neg = float(max(0.0, -np.nanmin(last)))
    return {"error": max(me, spread, neg), "scale": float(np.nanmax(last)), "mass_error": me,
            "spread": spread}


def _label(mask):
    """4-connected labels of a boolean array (0 = background)."""
    lab = np.zeros(mask.shape, int)
    n = 0
    ny, nx = mask.shape
    for r0 in range(ny):
        for c0 in range(nx):
            if mask[r0, c0] and not lab[r0, c0]:
                n += 1
                stack = [(r0, c0)]
                lab[r0, c0] = n
                while stack:
                    r, c = stack.pop()
                    for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                        if 0 <= rr < ny and 0 <= cc < nx and mask[rr, cc] and not lab[rr, cc]:
                            lab[rr, cc] = n
                            stack.append((rr, cc))
    return lab


def _depth(out):
    p = os.path.join(out, "depth.tif")
    return exact.read_band(p) if os.path.exists(p) else None


def sand_cone(out, dem, src_xy, gamma, volume):
    """A point source of `volume` on a support gentler than gamma: the exact
    pile max(h0, H - gamma r) (exact.cone).  Error: max |thickness - exact|
    relative to the exact apex H; 'misplaced' is the L1 difference relative
    to the volume."""
    h = _depth(out)
    if h is None:
        return _nan()
    g = exact.Grid(dem)
    ex, _ = exact.cone(g, g.z, src_xy[0], src_xy[1], gamma, volume)
    H = float(np.nanmax(ex))
    e, rms = exact.errors(h, ex)
    mis = float(np.nansum(np.abs(h - ex)) * g.area / volume)
    return {"error": e / H, "scale": H, "rms": rms / H, "misplaced": mis, "dx": g.dx}


def sand_roof(out, dem, gamma, w, t):
    """Uniform source w for t on the whole DEM with open edges: the exact
    min(w t, gamma d) (exact.roof).  Error: max |thickness - exact| relative
    to the exact maximum."""
    h = _depth(out)
    if h is None:
        return _nan()
    g = exact.Grid(dem)
    ex = exact.roof(g, gamma, w, t)
    sc = float(np.nanmax(ex))
    e, rms = exact.errors(h, ex)
    return {"error": e / sc, "scale": sc, "rms": rms / sc, "dx": g.dx}


def sand_layer(out, dem, w, t):
    """Uniform source on a support gentler than gamma (closed), or steeper
    than gamma everywhere (open: nothing stays): thickness w t, or 0.
    Error: max |thickness - exact| relative to w t."""
    h = _depth(out)
    if h is None:
        return _nan()
    return {"error": float(np.nanmax(np.abs(h - w * t))) / (w * t), "scale": w * t}


def sand_nothing_stays(out, w, t):
    h = _depth(out)
    if h is None:
        return _nan()
    return {"error": float(np.nanmax(np.abs(h))) / (w * t), "scale": w * t}


def sand_residuals(out, dem, gamma, thr=1e-3):
    """No exact answer (paper-fig2): over the snapshots of series.h5, the
    largest of (a) the relative mass error of a step, (b) the repose excess
    max(|dh|/dx / gamma - 1)^+ over faces between two sand cells, (c) the
    share of the flux magnitude carried across bare cells whose support is
    gentler than gamma (where sand cannot move under (12)-(13): the gap
    jumping of issue 11).  Each is dimensionless."""
    p = os.path.join(out, "series.h5")
    if not os.path.exists(p):
        return _nan()
    g = exact.Grid(dem)
    me = float(np.nanmax(np.abs(exact.read_series(p, "mass_error"))))
    d = exact.read_series(p, "depth")
    fx = exact.read_series(p, "flux_x")
    fy = exact.read_series(p, "flux_y")
    z = g.z
    # support slope per cell: the steepest one-sided face slope
    sx = np.zeros_like(z)
    sx[:, 1:] = np.maximum(sx[:, 1:], np.abs(np.diff(z, axis=1)) / g.dx)
    sx[:, :-1] = np.maximum(sx[:, :-1], np.abs(np.diff(z, axis=1)) / g.dx)
    sx[1:, :] = np.maximum(sx[1:, :], np.abs(np.diff(z, axis=0)) / g.dy)
    sx[:-1, :] = np.maximum(sx[:-1, :], np.abs(np.diff(z, axis=0)) / g.dy)
    gentle = sx <= gamma
    rep, bare = 0.0, 0.0
    for k in range(d.shape[0]):
        th = np.nan_to_num(d[k])
        h = z + th
        sand = th > thr
        for axis, step in ((1, g.dx), (0, g.dy)):
            dh = np.abs(np.diff(h, axis=axis)) / step
            both = (sand[:, 1:] & sand[:, :-1]) if axis == 1 else (sand[1:, :] & sand[:-1, :])
            if both.any():
                rep = max(rep, float(np.max(np.where(both, dh / gamma - 1.0, 0.0))))
        q = np.hypot(np.nan_to_num(fx[k]), np.nan_to_num(fy[k]))
        tot = float(q.sum())
        if tot > 0:
            bare = max(bare, float(q[(~sand) & gentle].sum()) / tot)
    return {"error": max(me, rep, bare), "scale": NAN, "mass_error": me, "repose_excess": rep,
            "bare_flux_share": bare}
