"""exact.py - the exact answers of docs/MATH.md section 2 computed from a DEM, and
the error measures `make bench` and `make stability` take against them.

Everything a raster holds is read through GDAL (python3-gdal), never from a
log line: the DEM, the output rasters (depth.tif) and the snapshots and
per-step records of series.h5 (GDAL's multidimensional HDF5 reader).  Arrays
are in GDAL's order, row 0 the northern edge; cell centres come from the
geotransform.  numpy (python3-numpy) does the arithmetic.

Exact answers (each is computed here from the DEM itself, never stored):
  level_for      gamma = 0, one closed basin: the level H with
                 sum over cells of (H - h0)^+ dx dy = V (the discrete volume)
  pour           gamma = 0, a closed DEM, volume V poured at one cell: the
                 basins fill in turn, each up to its spill level, the rest
                 running on to the next (two reservoirs, the chain of five)
  fill           gamma = 0, steady state with open edges: Priority-Flood
  cone           gamma > 0, a point source on a support gentler than gamma:
                 h = max(h0, H - gamma r) with H from the volume
  roof           the table problem h = min(w t, gamma d), d the distance to
                 the DEM's edge
"""
import heapq
import math
import sys

import numpy as np
from osgeo import gdal

gdal.UseExceptions()


class Grid:
    """A raster's cells: z (NaN where nodata), cell sizes, centres."""

    def __init__(self, path, band=1):
        ds = gdal.Open(path)
        b = ds.GetRasterBand(band)
        z = b.ReadAsArray().astype(np.float64)
        nd = b.GetNoDataValue()
        if nd is not None:
            z[z == nd] = np.nan
        z[~np.isfinite(z)] = np.nan
        gt = ds.GetGeoTransform()
        self.z = z
        self.gt = gt
        self.ny, self.nx = z.shape
        self.dx, self.dy = gt[1], -gt[5]
        self.area = self.dx * self.dy
        cols = np.arange(self.nx) + 0.5
        rows = np.arange(self.ny) + 0.5
        self.x = gt[0] + cols[None, :] * gt[1] + 0 * rows[:, None]
        self.y = gt[3] + rows[:, None] * gt[5] + 0 * cols[None, :]
        self.valid = np.isfinite(z)

    def cell_at(self, x, y):
        """(row, col) of the cell holding map point (x, y)."""
        c = int(math.floor((x - self.gt[0]) / self.gt[1]))
        r = int(math.floor((y - self.gt[3]) / self.gt[5]))
        return min(max(r, 0), self.ny - 1), min(max(c, 0), self.nx - 1)


def read_band(path, band=1):
    """A raster band as float64 with NaN where nodata."""
    return Grid(path, band).z


def read_series(path, name):
    """One variable of series.h5 (time series or snapshots) as an array,
    its no-data value (_FillValue) as NaN."""
    ds = gdal.OpenEx(path, gdal.OF_MULTIDIM_RASTER)
    a = ds.GetRootGroup().OpenMDArray(name)
    v = np.asarray(a.ReadAsArray(), dtype=np.float64)
    nd = a.GetNoDataValueAsDouble()
    if nd is not None and np.isfinite(nd):
        v[v == nd] = np.nan
    return v


def series_names(path):
    ds = gdal.OpenEx(path, gdal.OF_MULTIDIM_RASTER)
    return list(ds.GetRootGroup().GetMDArrayNames())


# ---- gamma = 0 -------------------------------------------------------------

def level_for(h0, mask, volume, area):
    """H with sum over mask of (H - h0)^+ * area = volume (exact: the sum is
    piecewise linear in H; solved on the sorted heights)."""
    z = np.sort(h0[mask & np.isfinite(h0)].ravel())
    if volume <= 0 or z.size == 0:
        return float(z[0]) if z.size else float("nan")
    csum = np.cumsum(z)
    for k in range(1, z.size + 1):
        top = z[k] if k < z.size else float("inf")
        # with the k lowest cells wet: V(H) = (k H - csum[k-1]) * area
        H = (volume / area + csum[k - 1]) / k
        if H <= top:
            return float(H)
    return float("inf")


_OFFSETS = {4: ((-1, 0), (1, 0), (0, -1), (0, 1)),
            8: ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))}


def _neighbours(r, c, ny, nx, conn=4):
    for dr, dc in _OFFSETS[conn]:
        rr, cc = r + dr, c + dc
        if 0 <= rr < ny and 0 <= cc < nx:
            yield rr, cc


def _depression(s, valid, start, conn=4):
    """Priority flood from `start` on surface s over valid cells, until the
    flood meets a cell lower than its level: returns (cells, spill level,
    spill cell) of the depression, or spill cell None when the flood
    covered everything reachable (a closed DEM full to its brim)."""
    ny, nx = s.shape
    seen = np.zeros(s.shape, bool)
    heap = [(s[start], 0, start)]
    seen[start] = True
    cells, level, order = [], s[start], 1
    while heap:
        key, _, cell = heapq.heappop(heap)
        if key < level - 1e-12:
            return cells, level, cell
        level = max(level, key)
        cells.append(cell)
        for nb in _neighbours(cell[0], cell[1], ny, nx, conn):
            if valid[nb] and not seen[nb]:
                seen[nb] = True
                heapq.heappush(heap, (s[nb], order, nb))
                order += 1
    return cells, level, None


def _descend(s, valid, cell, conn=4):
    """Follow the lowest lower neighbour to a cell with none lower."""
    ny, nx = s.shape
    while True:
        best, nxt = s[cell], None
        for nb in _neighbours(cell[0], cell[1], ny, nx, conn):
            if valid[nb] and s[nb] < best - 1e-12:
                best, nxt = s[nb], nb
        if nxt is None:
            return cell
        cell = nxt


def pour(h0, valid, src, volume, area, max_basins=100, conn=4):
    """The water surface after `volume` is poured at cell `src` of a closed
    DEM (gamma = 0, any step: docs/MATH.md 2, the two reservoirs): descend to a
    pit, fill its depression to its spill level or until the water is used
    up, and carry the rest on from the spill cell (on the 4- or 8-neighbour
    stencil, conn).  A lake that would merge
    with a full one upstream is outside what this computes: ValueError."""
    s = np.where(valid, h0, np.nan).astype(np.float64)
    left, at = float(volume), src
    full = np.zeros(s.shape, bool)
    for _ in range(max_basins):
        pit = _descend(s, valid, at, conn)
        # the flat lake the pit may belong to spreads from it in the flood
        cells, spill_level, spill = _depression(s, valid, pit, conn)
        idx = tuple(np.array(cells).T)
        cap = float(np.sum(spill_level - s[idx]) * area)
        if spill is None or left <= cap:
            mask = np.zeros(s.shape, bool)
            mask[idx] = True
            H = _level_over(s, mask, left, area)
            s[idx] = np.maximum(s[idx], H)
            return s
        if full[idx].any() and cap > 0:
            raise ValueError("pour: lakes merge; not handled")
        s[idx] = spill_level
        full[idx] = True
        left -= cap
        at = spill
    raise ValueError("pour: too many basins")


def _level_over(s, mask, volume, area):
    """Level of `volume` added over the cells of mask on surface s."""
    return level_for(s, mask, volume, area) if volume > 0 else float(np.nanmin(s[mask]))


def fill(h0, valid, open_edges=True, conn=4):
    """Priority-Flood (Barnes et al. 2014), 4- or 8-connected: the depression-
    filled surface; seeds are the edge cells (open edges) and the valid
    cells beside nodata (nodata outlets)."""
    ny, nx = h0.shape
    s = np.where(valid, h0, np.nan).astype(np.float64)
    seen = ~valid.copy()
    heap, order = [], 0
    for r in range(ny):
        for c in range(nx):
            if not valid[r, c]:
                continue
            edge = open_edges and (r in (0, ny - 1) or c in (0, nx - 1))
            hole = any(not valid[nb] for nb in _neighbours(r, c, ny, nx, conn))
            if edge or hole:
                heapq.heappush(heap, (s[r, c], order, (r, c)))
                order += 1
                seen[r, c] = True
    while heap:
        key, _, cell = heapq.heappop(heap)
        for nb in _neighbours(cell[0], cell[1], ny, nx, conn):
            if not seen[nb]:
                seen[nb] = True
                s[nb] = max(s[nb], key)
                heapq.heappush(heap, (s[nb], order, nb))
                order += 1
    return s


# ---- gamma > 0 -------------------------------------------------------------

def cone(g, h0, xc, yc, gamma, volume):
    """Thickness of the pile max(h0, H - gamma r) - h0 around (xc, yc) whose
    volume on the grid is `volume` (exact for a support gentler than gamma:
    docs/MATH.md 2, the cone; over a pit the pit fills first)."""
    r = np.hypot(g.x - xc, g.y - yc)
    base = np.where(g.valid, h0, np.nan)

    def vol(H):
        return float(np.nansum(np.maximum(base, H - gamma * r) - base) * g.area)

    lo, hi = float(np.nanmin(base)), float(np.nanmax(base)) + gamma * (g.nx * g.dx + g.ny * g.dy) + 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if vol(mid) < volume:
            lo = mid
        else:
            hi = mid
    H = 0.5 * (lo + hi)
    return np.where(g.valid, np.maximum(base, H - gamma * r) - base, np.nan), H


def cone_radius(gamma, volume, fraction=1.0):
    """R of a cone of `volume` (fraction 1: whole cone, 1/2 against a wall)."""
    return (3.0 * volume / (math.pi * gamma * fraction)) ** (1.0 / 3.0)


def roof(g, gamma, w, t):
    """The table problem on the whole DEM with open edges: thickness
    min(w t, gamma d), d the distance from the cell centre to the DEM's
    edge (docs/MATH.md 2)."""
    x0, y1 = g.gt[0], g.gt[3]
    x1, y0 = x0 + g.nx * g.dx, y1 - g.ny * g.dy
    d = np.minimum(np.minimum(g.x - x0, x1 - g.x), np.minimum(g.y - y0, y1 - g.y))
    return np.minimum(w * t, gamma * d)


# ---- error measures --------------------------------------------------------

def errors(got, exact, mask=None):
    """max |got - exact|, RMS, over mask (default: where both are finite)."""
    m = np.isfinite(got) & np.isfinite(exact)
    if mask is not None:
        m &= mask
    if not m.any():
        return float("nan"), float("nan")
    d = np.abs(got[m] - exact[m])
    return float(d.max()), float(math.sqrt(float(np.mean(d * d))))


def main(argv):
    """exact.py level DEM VOLUME: the level of one closed basin (a check)."""
    if len(argv) == 3 and argv[0] == "level":
        g = Grid(argv[1])
        print(level_for(g.z, g.valid, float(argv[2]), g.area))
        return 0
    print("usage: exact.py level DEM VOLUME", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
