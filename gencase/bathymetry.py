"""``<drawbathymetry>``: a terrain surface from scattered XYZ points, drawn as a surface of the lattice.

GenCase's bathymetry command (GenCase_CaseTemplate.xml; main/18 Bathymetry) builds a regular grid of heights:

1. ``<zpoints file>``: the x y z rows of the file (white space or commas; ``#`` comments), put through its
   ``<move>``, ``<rotate angx angy angz>`` (counter-clockwise, as ``<drawrotate>``) and ``<scale>`` in the order
   of the child elements, then restricted to ``<selection><point x y/><size x y/></selection>`` (in x, y);
2. ``<grid dp>``: the grid nodes ``initdomain.point + (i, j)·dp`` over ``<initdomain><size>`` (ends included),
   their z interpolated linearly from the points (Delaunay triangulation, scipy ``griddata``), the nearest point
   outside their convex hull;
3. ``<expands>``: ``<xmin size z [size2 z2]>`` (and xmax, ymin, ymax) adds ``round(size/dp)`` rows beyond that
   side, z going linearly from the edge to ``z`` (without ``z``: constant), then ``size2`` more towards ``z2``;
4. ``<periodicy rampwidth flatwidth>`` (and periodicx): the two y (x) ends are made equal — over ``flatwidth``
   at each end the height is the mean of the two end rows, over the following ``rampwidth`` it blends linearly
   back to the grid;
5. ``<finalmove>`` moves the grid; the grid cells (two triangles each) are drawn with
   :meth:`gencase.geometry.Drawing.draw_triangles` (nodes within dp/2 of the surface).

[INF: GenCase is closed source; the interpolation and the ramp shapes above are nnsph's reading of the
template, not verified against GenCase's own output.] ``savepoints``/``savegrid`` (debug VTKs) are ignored.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .geometry import euler_ccw, scaling, translation
from .shapes import GeometryError


def read_points(path: Path) -> np.ndarray:
    """The (n, 3) points of an XYZ file."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise GeometryError(f"cannot read bathymetry file '{path.name}': {exc.strerror}") from None
    rows = []
    for k, line in enumerate(text.splitlines(), 1):
        line = line.split("#")[0].replace(",", " ").replace(";", " ").strip()
        if not line:
            continue
        try:
            vals = [float(v) for v in line.split()]
        except ValueError:
            raise GeometryError(f"{path.name}:{k}: not three numbers: '{line[:40]}'") from None
        if len(vals) < 3:
            raise GeometryError(f"{path.name}:{k}: needs x y z, got {len(vals)} values")
        if not all(math.isfinite(v) for v in vals[:3]):
            raise GeometryError(f"{path.name}:{k}: x y z must be finite numbers, got '{line[:40]}'")
        rows.append(vals[:3])
    if len(rows) < 3:
        raise GeometryError(f"bathymetry file '{path.name}' has fewer than 3 points")
    return np.array(rows)


def transform(points: np.ndarray, transforms) -> np.ndarray:
    """``transforms``: list of ("move"|"rotate"|"scale", xyz) in child order (the first acts first)."""
    m = np.eye(4)
    for kind, v in transforms:
        m = {"move": translation, "scale": scaling, "rotate": euler_ccw}[kind](v) @ m
    return points @ m[:3, :3].T + m[:3, 3]


def grid_heights(points: np.ndarray, origin, size, dp: float):
    """x (nx,), y (ny,), z (ny, nx) of the grid over origin..origin+size interpolated from the points."""
    from scipy.interpolate import griddata

    if not dp > 0:
        raise GeometryError(f"grid dp must be > 0, got {dp}")
    nx = int(round(size[0] / dp)) + 1
    ny = int(round(size[1] / dp)) + 1
    if nx < 2 or ny < 1:
        raise GeometryError(f"the bathymetry grid {size[0]:g} x {size[1]:g} has fewer than 2 nodes at dp={dp:g}")
    x = origin[0] + dp * np.arange(nx)
    y = origin[1] + dp * np.arange(ny)
    gx, gy = np.meshgrid(x, y)
    xy = points[:, :2]
    z = griddata(xy, points[:, 2], (gx, gy), method="linear")
    if np.any(np.isnan(z)):
        near = griddata(xy, points[:, 2], (gx, gy), method="nearest")
        z = np.where(np.isnan(z), near, z)
    return x, y, z


def expand(x, y, z, side: str, dp: float, segments):
    """Add rows beyond ``side`` (xmin|xmax|ymin|ymax); ``segments`` = [(size, ztarget or None), ...]."""
    for size, zt in segments:
        n = int(round(size / dp))
        if n < 0:
            raise GeometryError(f"<expands><{side}>: a negative size is not implemented by nnsph")
        if n == 0:
            continue
        axis = 1 if side[0] == "x" else 0          # z is (ny, nx): x along axis 1
        first = side.endswith("min")
        edge = np.take(z, 0 if first else -1, axis=axis)
        frac = np.arange(1, n + 1) / n
        target = edge if zt is None else np.full_like(edge, zt)
        rows = edge[None, :] + frac[:, None] * (target - edge)[None, :]       # (n, len(edge)), outward
        if axis == 1:
            rows = rows.T                                                       # (ny, n)
            ext = x[0] - dp * np.arange(n, 0, -1) if first else x[-1] + dp * np.arange(1, n + 1)
            x = np.concatenate([ext, x]) if first else np.concatenate([x, ext])
            z = np.concatenate([rows[:, ::-1], z], axis=1) if first else np.concatenate([z, rows], axis=1)
        else:
            ext = y[0] - dp * np.arange(n, 0, -1) if first else y[-1] + dp * np.arange(1, n + 1)
            y = np.concatenate([ext, y]) if first else np.concatenate([y, ext])
            z = np.concatenate([rows[::-1], z], axis=0) if first else np.concatenate([z, rows], axis=0)
    return x, y, z


def periodic(coord, z, axis: int, ramp: float, flat: float):
    """Make the two ends along ``axis`` (0: y rows, 1: x columns) equal (see the module docstring)."""
    s = coord - coord[0]
    length = s[-1]
    mean = 0.5 * (np.take(z, 0, axis=axis) + np.take(z, -1, axis=axis))
    d = np.minimum(s, length - s)                   # distance to the nearer end
    w = np.clip(1.0 - (d - flat) / ramp, 0.0, 1.0) if ramp > 0 else (d <= flat).astype(float)
    w = w[:, None] if axis == 0 else w[None, :]
    m = mean[None, :] if axis == 0 else mean[:, None]
    return (1 - w) * z + w * m


def triangles(x, y, z, move=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The grid cells as (2·cells, 3, 3) triangles."""
    gx, gy = np.meshgrid(x, y)
    p = np.stack([gx, gy, z], axis=-1) + np.asarray(move, dtype=float)
    a, b, c, d = p[:-1, :-1], p[:-1, 1:], p[1:, 1:], p[1:, :-1]
    t1 = np.stack([a, b, c], axis=-2).reshape(-1, 3, 3)
    t2 = np.stack([a, c, d], axis=-2).reshape(-1, 3, 3)
    if len(y) == 1:                                  # a single row: a strip of zero width is no surface
        raise GeometryError("the bathymetry grid has a single row in y")
    return np.concatenate([t1, t2])
