"""Triangle meshes (``drawfilestl`` / ``drawfileply``) on the lattice: loading, surface band, inside test.

Two vectorised lattice rasterisers, both deterministic (plain float64 numpy, no random ray directions):

* :func:`surface_band` — the nodes within distance ``r`` of any triangle (``r = dp/2``: the smallest band that no
  lattice path of face neighbours can cross, so a drawn surface is a barrier to ``fillbox``). In 2D the band is
  taken around the mesh's section with the lattice plane (:func:`section_segments`), measured in that plane.
* :func:`inside_mask` — the nodes inside a closed mesh, by counting signed crossings of vertical rays (one ray per
  lattice column, a scan-line voxelisation): the winding number when the mesh is consistently oriented, else the
  crossing parity. The rays are shifted by ~1e-7·dp in x and y so that they do not hit mesh edges and vertices that
  sit on lattice lines; nodes within the tolerance of a crossing count as inside (closed solid).

Candidates are generated per triangle over its bounding columns only (ragged index ranges), never per node.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .shapes import GeometryError

_CHUNK = 2_000_000          # candidate (triangle, node) pairs evaluated at once


def load_mesh(path: Path):
    """Read an STL/PLY (any format trimesh reads) as one triangle mesh; GeometryError names the file (and the first
    vertex that is not a finite number)."""
    path = Path(path)
    if not path.is_file():
        raise GeometryError(f"mesh file '{path}' not found")
    mesh = _load_vtk(path) if path.suffix.lower() in (".vtk", ".vtp", ".vtu") else _load_trimesh(path)
    bad = np.flatnonzero(~np.isfinite(np.asarray(mesh.vertices, dtype=np.float64)).all(axis=1))
    if len(bad):
        raise GeometryError(f"mesh file '{path.name}': {len(bad)} vertices are not finite numbers (the first: "
                            f"{tuple(float(v) for v in mesh.vertices[bad[0]])})")
    mesh.process()          # merge duplicate vertices (trimesh's default on loading), once the vertices are checked
    return mesh


def _load_trimesh(path: Path):
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)    # processing would drop NaN vertices
    except Exception as exc:                     # trimesh raises many kinds for a corrupt file
        raise GeometryError(f"cannot read mesh file '{path.name}': {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise GeometryError(f"mesh file '{path.name}' holds no triangles")
    return mesh


def _load_vtk(path: Path):
    """A VTK surface (``drawfilevtk``: legacy .vtk, .vtp, .vtu) as one triangle mesh: its polygons triangulated
    (pyvista reads the file)."""
    import pyvista
    import trimesh

    try:
        data = pyvista.read(str(path))
        surf = (data if isinstance(data, pyvista.PolyData) else data.extract_surface()).triangulate()
    except Exception as exc:                     # VTK readers raise many kinds for a corrupt file
        raise GeometryError(f"cannot read VTK file '{path.name}': {exc}") from None
    faces = np.asarray(surf.faces).reshape(-1, 4)[:, 1:] if surf.n_cells else np.zeros((0, 3), dtype=np.int64)
    if len(faces) == 0:
        raise GeometryError(f"VTK file '{path.name}' holds no polygons")
    return trimesh.Trimesh(vertices=np.asarray(surf.points, dtype=np.float64), faces=faces, process=False)


def _ragged(counts: np.ndarray):
    """For ranges of lengths ``counts``: (owner index, position within the range) of every element."""
    counts = np.asarray(counts, dtype=np.int64)
    owner = np.repeat(np.arange(len(counts)), counts)
    starts = np.cumsum(counts) - counts
    return owner, np.arange(int(counts.sum()), dtype=np.int64) - starts[owner]


def _chunks(counts: np.ndarray):
    """Split item indices into consecutive groups whose summed counts stay near ``_CHUNK``."""
    total = np.cumsum(counts)
    start = 0
    while start < len(counts):
        base = total[start - 1] if start else 0
        stop = int(np.searchsorted(total, base + _CHUNK, side="right"))
        stop = max(stop, start + 1)
        yield np.arange(start, min(stop, len(counts)))
        start = stop


def _index_range(lo, hi, origin, dp, ilo, ihi):
    """Lattice indices i with lo ≤ origin + i·dp ≤ hi, clipped to [ilo, ihi] (arrays of triangle bounds)."""
    i0 = np.maximum(np.ceil((lo - origin) / dp - 1e-9).astype(np.int64), ilo)
    i1 = np.minimum(np.floor((hi - origin) / dp + 1e-9).astype(np.int64), ihi)
    return i0, i1


def surface_band(tris: np.ndarray, origin, dp: float, lo, hi, r: float) -> np.ndarray:
    """Boolean block (z, y, x) over lattice indices lo..hi (inclusive, 3-vectors in x, y, z order) marking the
    nodes within distance ``r`` of any of the triangles ``tris`` (F, 3, 3) — 3D lattices."""
    import trimesh

    origin = np.asarray(origin, dtype=np.float64)
    lo = np.asarray(lo, dtype=np.int64)
    hi = np.asarray(hi, dtype=np.int64)
    shape = tuple(int(n) for n in (hi - lo + 1)[::-1])
    band = np.zeros(shape, dtype=bool)
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    length = np.linalg.norm(normal, axis=1)
    keep = length > 1e-12 * dp * dp
    tris, normal = tris[keep], normal[keep] / length[keep, None]
    if len(tris) == 0:
        return band
    dominant = np.argmax(np.abs(normal), axis=1)
    tmin, tmax = tris.min(axis=1), tris.max(axis=1)
    r2 = r * r
    for c in range(3):
        sel = np.flatnonzero(dominant == c)
        if len(sel) == 0:
            continue
        a, b = [ax for ax in range(3) if ax != c]
        ia0, ia1 = _index_range(tmin[sel, a] - r, tmax[sel, a] + r, origin[a], dp, lo[a], hi[a])
        ib0, ib1 = _index_range(tmin[sel, b] - r, tmax[sel, b] + r, origin[b], dp, lo[b], hi[b])
        na, nb = np.maximum(ia1 - ia0 + 1, 0), np.maximum(ib1 - ib0 + 1, 0)
        for part in _chunks(na * nb):
            owner, k = _ragged((na * nb)[part])
            t = sel[part][owner]
            ia = ia0[part][owner] + k // nb[part][owner]
            ib = ib0[part][owner] + k % nb[part][owner]
            pa, pb = origin[a] + ia * dp, origin[b] + ib * dp
            n = normal[t]
            v0 = tris[t, 0]
            # height of the triangle's plane over the column; a node within r of the triangle is within r of
            # the plane, i.e. within r/|n_c| of this height along the column (at most 2 nodes, since |n_c| ≥ 1/√3)
            pc = v0[:, c] - (n[:, a] * (pa - v0[:, a]) + n[:, b] * (pb - v0[:, b])) / n[:, c]
            half = r / np.abs(n[:, c])
            ic_first = np.ceil((pc - half - origin[c]) / dp - 1e-9).astype(np.int64)
            for m in range(3):
                ic = ic_first + m
                pcn = origin[c] + ic * dp
                ok = (pcn <= pc + half + 1e-9 * dp) & (ic >= lo[c]) & (ic <= hi[c])
                if not ok.any():
                    continue
                pts = np.empty((int(ok.sum()), 3))
                pts[:, a], pts[:, b], pts[:, c] = pa[ok], pb[ok], pcn[ok]
                near = trimesh.triangles.closest_point(tris[t[ok]], pts)
                hit = np.einsum("ij,ij->i", near - pts, near - pts) <= r2
                idx = np.empty((int(hit.sum()), 3), dtype=np.int64)
                idx[:, a], idx[:, b], idx[:, c] = ia[ok][hit], ib[ok][hit], ic[ok][hit]
                idx -= lo
                band[idx[:, 2], idx[:, 1], idx[:, 0]] = True
    return band


def section_segments(mesh_vertices: np.ndarray, faces: np.ndarray, y0: float) -> np.ndarray:
    """The mesh's cut with the plane y = y0 as segments (S, 2, 2) in (x, z)."""
    import trimesh

    m = trimesh.Trimesh(vertices=mesh_vertices, faces=faces, process=False)
    seg = trimesh.intersections.mesh_plane(m, plane_normal=[0.0, 1.0, 0.0], plane_origin=[0.0, y0, 0.0])
    seg = np.asarray(seg, dtype=np.float64).reshape(-1, 2, 3)
    return seg[:, :, [0, 2]]


def surface_band_2d(segments: np.ndarray, origin, dp: float, lo, hi, r: float) -> np.ndarray:
    """Like :func:`surface_band` for a 2D lattice (one y-row): the nodes within ``r`` of segments (S, 2, 2) in
    (x, z). Returns a block of shape (nz, 1, nx)."""
    origin = np.asarray(origin, dtype=np.float64)
    lo = np.asarray(lo, dtype=np.int64)
    hi = np.asarray(hi, dtype=np.int64)
    band = np.zeros((int(hi[2] - lo[2] + 1), 1, int(hi[0] - lo[0] + 1)), dtype=bool)
    if len(segments) == 0:
        return band
    smin, smax = segments.min(axis=1), segments.max(axis=1)
    ix0, ix1 = _index_range(smin[:, 0] - r, smax[:, 0] + r, origin[0], dp, lo[0], hi[0])
    iz0, iz1 = _index_range(smin[:, 1] - r, smax[:, 1] + r, origin[2], dp, lo[2], hi[2])
    nx, nz = np.maximum(ix1 - ix0 + 1, 0), np.maximum(iz1 - iz0 + 1, 0)
    for part in _chunks(nx * nz):
        owner, k = _ragged((nx * nz)[part])
        s = part[owner]
        ix = ix0[s] + k // nz[s]
        iz = iz0[s] + k % nz[s]
        p = np.stack([origin[0] + ix * dp, origin[2] + iz * dp], axis=1)
        a, b = segments[s, 0], segments[s, 1]
        ab = b - a
        den = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
        d = p - (a + t[:, None] * ab)
        hit = np.einsum("ij,ij->i", d, d) <= r * r
        band[iz[hit] - lo[2], 0, ix[hit] - lo[0]] = True
    return band


def inside_mask(tris: np.ndarray, origin, dp: float, lo, hi, tol: float, winding: bool) -> np.ndarray:
    """Boolean block (z, y, x) over lattice indices lo..hi marking the nodes inside the closed surface ``tris``.

    Each lattice column (x_i, y_j) casts a vertical ray; a triangle whose xy projection contains the (shifted)
    column contributes a crossing at its height with sign −sign(n_z) (entering through a downward-facing
    triangle of an outward-oriented mesh is +1). A node is inside when the crossing sum below it — taken at
    z ± tol, so nodes on the surface count as inside — is non-zero (``winding``) or odd (parity).
    """
    origin = np.asarray(origin, dtype=np.float64)
    lo = np.asarray(lo, dtype=np.int64)
    hi = np.asarray(hi, dtype=np.int64)
    nzb, nyb, nxb = (int(n) for n in (hi - lo + 1)[::-1])
    ex, ey = 1.2345678e-7 * dp, 2.3456789e-7 * dp          # ray shift off the lattice lines
    x, y, z = tris[:, :, 0], tris[:, :, 1], tris[:, :, 2]
    area2 = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    keep = np.abs(area2) > 0
    tris, area2 = tris[keep], area2[keep]
    delta_p = np.zeros((nzb + 1, nyb, nxb), dtype=np.int32)
    delta_m = np.zeros((nzb + 1, nyb, nxb), dtype=np.int32)
    if len(tris):
        x, y, z = tris[:, :, 0], tris[:, :, 1], tris[:, :, 2]
        ix0, ix1 = _index_range(x.min(axis=1) - ex, x.max(axis=1) - ex, origin[0], dp, lo[0], hi[0])
        iy0, iy1 = _index_range(y.min(axis=1) - ey, y.max(axis=1) - ey, origin[1], dp, lo[1], hi[1])
        nx, ny = np.maximum(ix1 - ix0 + 1, 0), np.maximum(iy1 - iy0 + 1, 0)
        for part in _chunks(nx * ny):
            owner, k = _ragged((nx * ny)[part])
            t = part[owner]
            ix = ix0[t] + k // ny[t]
            iy = iy0[t] + k % ny[t]
            px, py = origin[0] + ix * dp + ex, origin[1] + iy * dp + ey
            x0, x1, x2 = x[t, 0], x[t, 1], x[t, 2]
            y0, y1, y2 = y[t, 0], y[t, 1], y[t, 2]
            w0 = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)     # edge v0v1, weight of v2
            w1 = (x2 - x1) * (py - y1) - (y2 - y1) * (px - x1)     # edge v1v2, weight of v0
            w2 = (x0 - x2) * (py - y2) - (y0 - y2) * (px - x2)     # edge v2v0, weight of v1
            hit = ((w0 >= 0) & (w1 >= 0) & (w2 >= 0)) | ((w0 <= 0) & (w1 <= 0) & (w2 <= 0))
            if not hit.any():
                continue
            t, ix, iy = t[hit], ix[hit], iy[hit]
            a2 = area2[t]
            zc = (w1[hit] * z[t, 0] + w2[hit] * z[t, 1] + w0[hit] * z[t, 2]) / a2
            sign = np.where(a2 > 0, -1, 1).astype(np.int32) if winding else np.ones(len(t), dtype=np.int32)
            kp = np.clip(np.floor((zc - tol - origin[2]) / dp).astype(np.int64) + 1 - lo[2], 0, nzb)
            km = np.clip(np.floor((zc + tol - origin[2]) / dp).astype(np.int64) + 1 - lo[2], 0, nzb)
            np.add.at(delta_p, (kp, iy - lo[1], ix - lo[0]), sign)
            np.add.at(delta_m, (km, iy - lo[1], ix - lo[0]), sign)
    wp = np.cumsum(delta_p, axis=0)[:nzb]
    wm = np.cumsum(delta_m, axis=0)[:nzb]
    if winding:
        return (wp != 0) | (wm != 0)
    return (wp % 2 != 0) | (wm % 2 != 0)
