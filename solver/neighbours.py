"""Neighbour search: a cell-linked list rebuilt every force evaluation, with the particle arrays reordered by cell.

The grid has cells of at least 2h (the kernel support) per axis, so the neighbours of a particle lie in its own cell
and the adjacent ones. Particles are stored sorted by cell (linear index ``c = ix + ncx*(iy + ncy*iz)``) and, within
a cell, real particles by increasing ``idp`` followed by periodic images in the order they were made. That order is
a function of the positions and ids only — not of the history — so a resumed run interacts the particles in exactly
the same order as an uninterrupted one (bit-identical results for the same thread count).

Because cells of one row (same iy, iz) are contiguous, the cells ``ix-R..ix+R`` of a row are a single index
range. The force pass uses the symmetric *half stencil*: each pair is visited once, from the particle whose cell
comes first; :func:`stencil_rows` gives, for a cell, the index ranges of the "forward" rows. With cells of
2h/R the stencil reaches R cells: R = 1 (cells of 2h, 3 + 1 rows in 2D) or R = 2 (cells of h: fewer candidates,
50 % of them neighbours in 2D instead of 35 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .boundary import is_boundary


@dataclass
class Grid:
    """A uniform cell grid: ``origin`` [m], cell ``size`` [m] (>= 2h) and cell counts per axis."""

    origin: np.ndarray
    size: np.ndarray
    n: np.ndarray
    reach: int = 1

    @property
    def ncells(self) -> int:
        return int(self.n[0] * self.n[1] * self.n[2])

    @classmethod
    def covering(cls, lo, hi, support: float, dim: int, reach: int = 1) -> "Grid":
        """The grid over the box [lo, hi] with cells no smaller than ``support``/``reach`` (one cell across y in
        2D)."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        n = np.ones(3, dtype=np.int64)
        size = np.ones(3)
        support = support / reach
        for a in range(3):
            length = hi[a] - lo[a]
            if dim == 2 and a == 1:
                n[a], size[a] = 1, max(length, support)
                continue
            n[a] = max(1, int(math.floor(length / support * (1.0 - 1e-12))))
            size[a] = max(length / n[a], support) if n[a] > 1 else max(length, support)
        return cls(lo.copy(), size, n, reach)


@dataclass
class CellList:
    """The cell list of a run: the grid, the cell offsets of the sorted particles (``cbeg``, n_cells + 1; the
    particles of cell c are ``cbeg[c]..cbeg[c+1]-1``), the sort's scratch (``cptr``, ``inv``: index by particle
    id) and the thread partition ``tcell`` (thread t owns cells ``tcell[t]..tcell[t+1]-1``). Filled by
    :func:`counting_sort` after each neighbour sort; read by the force pass, the gradient passes and the implicit
    step."""

    grid: Grid
    cbeg: np.ndarray
    cptr: np.ndarray
    tcell: np.ndarray
    inv: np.ndarray

    @classmethod
    def empty(cls, grid: Grid, nthreads: int, n_ids: int) -> "CellList":
        return cls(grid, np.zeros(grid.ncells + 1, np.int32), np.zeros(grid.ncells, np.int32),
                   np.zeros(nthreads + 1, np.int64), np.full(n_ids, -1, np.int32))

    @property
    def n(self) -> np.ndarray:
        return self.grid.n

    @property
    def reach(self) -> int:
        return self.grid.reach

    @property
    def ncells(self) -> int:
        return self.grid.ncells

    def nbytes(self) -> int:
        return self.cbeg.nbytes + self.cptr.nbytes + self.tcell.nbytes + self.inv.nbytes


@njit(cache=True, inline="always")
def stencil_rows(c, n, reach, cbeg, rs, re):
    """Index ranges of the forward rows of cell ``c`` for the half stencil of ``reach`` cells (cells of at least
    2h/reach). Row 0 is the own row, searched from i+1 to ``re[0]`` (the own cell and the next ``reach`` cells);
    rows 1.. are full rows of 2·reach + 1 cells: (iy+1..iy+reach, iz) and (iy-reach..iy+reach, iz+1..iz+reach).
    Writes ``rs``/``re`` and returns the number of rows."""
    ncx, ncy, ncz = n[0], n[1], n[2]
    nxy = ncx * ncy
    iz = c // nxy
    rem = c - iz * nxy
    iy = rem // ncx
    ix = rem - iy * ncx
    xlo = ix - reach if ix >= reach else 0
    xhi = ix + reach if ix + reach < ncx else ncx - 1
    re[0] = cbeg[(iz * ncy + iy) * ncx + xhi + 1]
    k = 1
    for dz in range(reach + 1):
        zz = iz + dz
        if zz >= ncz:
            break
        for dy in range(-reach, reach + 1):
            if dz == 0 and dy <= 0:
                continue
            yy = iy + dy
            if yy < 0 or yy >= ncy:
                continue
            b = (zz * ncy + yy) * ncx
            rs[k] = cbeg[b + xlo]
            re[k] = cbeg[b + xhi + 1]
            k += 1
    return k


def stencil_rows_max(reach: int) -> int:
    """The largest number of rows :func:`stencil_rows` returns (3D)."""
    return 1 + reach + reach * (2 * reach + 1)


@njit(cache=True, inline="always")
def cell_of(x, y, z, origin, isize, n):
    """Linear cell index of a point (clamped into the grid)."""
    ix = int(math.floor((x - origin[0]) * isize[0]))
    iy = int(math.floor((y - origin[1]) * isize[1]))
    iz = int(math.floor((z - origin[2]) * isize[2]))
    ix = min(max(ix, 0), n[0] - 1)
    iy = min(max(iy, 0), n[1] - 1)
    iz = min(max(iz, 0), n[2] - 1)
    return ix + n[0] * (iy + n[1] * iz)


@njit(cache=True)
def build_inverse(idp, img, out, m, inv):
    """``inv[idp] = index`` of every valid real particle among the first ``m`` entries (others -1)."""
    inv[:] = -1
    for i in range(m):
        if img[i] == 0 and out[i] == 0:
            inv[idp[i]] = i


@njit(cache=True, parallel=True)
def compute_cells(pos, lo, hi, origin, isize, n, cell):
    """Cell index of the entries ``lo..hi`` (parallel)."""
    for i in prange(lo, hi):
        cell[i] = cell_of(pos[i, 0], pos[i, 1], pos[i, 2], origin, isize, n)


@njit(cache=True)
def counting_sort(inv, cell, g_lo, g_hi, ncells, cbeg, cptr, perm, nthreads, tcell):
    """Counting sort by cell: reals in idp order (``inv``), then the images ``g_lo..g_hi``.

    Fills ``cbeg`` (ncells + 1 offsets), ``perm`` (new index → old index) and ``tcell`` (the first cell of each of
    ``nthreads`` chunks with about equal particle counts). Returns the number of sorted entries.
    """
    for c in range(ncells + 1):
        cbeg[c] = 0
    ninv = inv.shape[0]
    for k in range(ninv):
        i = inv[k]
        if i >= 0:
            cbeg[cell[i] + 1] += 1
    for g in range(g_lo, g_hi):
        cbeg[cell[g] + 1] += 1
    for c in range(ncells):
        cbeg[c + 1] += cbeg[c]
    for c in range(ncells):
        cptr[c] = cbeg[c]
    for k in range(ninv):
        i = inv[k]
        if i >= 0:
            c = cell[i]
            perm[cptr[c]] = i
            cptr[c] += 1
    for g in range(g_lo, g_hi):
        c = cell[g]
        perm[cptr[c]] = g
        cptr[c] += 1
    m = cbeg[ncells]
    tcell[0] = 0
    c = 0
    for t in range(1, nthreads):
        target = (m * t) // nthreads
        while c < ncells and cbeg[c] < target:
            c += 1
        tcell[t] = c
    tcell[nthreads] = ncells
    return m


@njit(cache=True, parallel=True)
def gather_1d(src, perm, m, dst):
    """``dst[k] = src[perm[k]]`` for k < m."""
    for k in prange(m):
        dst[k] = src[perm[k]]


@njit(cache=True, parallel=True)
def gather_2d(src, perm, m, dst):
    """Row gather ``dst[k, :] = src[perm[k], :]`` for k < m."""
    w = src.shape[1]
    for k in prange(m):
        p = perm[k]
        for a in range(w):
            dst[k, a] = src[p, a]


# -- reference implementations (tests) -----------------------------------------------------------------------------

@njit(cache=True)
def count_pairs_half(pos, ph, img, m, cbeg, n, reach, r2max, nph):
    """Pairs with 0 < r² < r2max that the force pass computes (not boundary–boundary, not image–image), found
    with the half stencil, and the per-particle counts (tests compare them with a brute-force search)."""
    counts = np.zeros(m, dtype=np.int64)
    nmax = 1 + reach + reach * (2 * reach + 1)     # stencil_rows_max
    rs = np.zeros(nmax, dtype=np.int64)
    re = np.zeros(nmax, dtype=np.int64)
    total = 0
    for c in range(n[0] * n[1] * n[2]):
        i0 = cbeg[c]
        i1 = cbeg[c + 1]
        if i0 == i1:
            continue
        nrows = stencil_rows(c, n, reach, cbeg, rs, re)
        for i in range(i0, i1):
            for row in range(nrows):
                js = i + 1 if row == 0 else rs[row]
                for j in range(js, re[row]):
                    if (is_boundary(ph[i], nph) and is_boundary(ph[j], nph)) or (img[i] != 0 and img[j] != 0):
                        continue
                    dx = pos[i, 0] - pos[j, 0]
                    dy = pos[i, 1] - pos[j, 1]
                    dz = pos[i, 2] - pos[j, 2]
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 < r2max and r2 > 1e-18:
                        counts[i] += 1
                        counts[j] += 1
                        total += 1
    return total, counts
