"""Periodic boundaries (DualSPHysics semantics, reference/dualsphysics.md §2.12).

On a periodic axis a the domain is ``[lo_a, lo_a + L_a)`` with ``L_a`` = particle extent + dp (computed once from
the initial particles). A particle leaving through the upper face is moved by the image shift
``inc_a = (-L_a on axis a, the user's increments on the other axes)``; through the lower face by ``-inc_a``.

Neighbours across a face are found through *images*: before every force evaluation each particle within 2h of a
periodic face gets a copy shifted by ∓inc_a (images of images give the corners when two axes are periodic). Images
live in the 2h-wide grid margin beyond the faces, take part in the interactions as neighbours only and are never
integrated or written. In the half-stencil force pass a real–image pair contributes only to the real particle: the
same physical pair is visited a second time from the other side (the other particle and the image of the first),
so each particle receives each pair contribution exactly once.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

AXES = "xyz"


def image_shifts(periodic: dict, lo: np.ndarray, length: np.ndarray) -> np.ndarray:
    """(3, 3) array: row a is the image shift inc_a of axis a (zeros for non-periodic axes)."""
    inc = np.zeros((3, 3))
    for a, ax in enumerate(AXES):
        if ax in periodic:
            inc[a, :] = periodic[ax]
            inc[a, a] = -length[a]
    return inc


@njit(cache=True, parallel=True)
def wrap_positions(pos, img, m, isper, lo, length, inc):
    """Move real particles that left through a periodic face back into the domain."""
    for i in prange(m):
        if img[i] != 0:
            continue
        for a in range(3):
            if not isper[a]:
                continue
            x = pos[i, a]
            if x >= lo[a] + length[a]:
                for b in range(3):
                    pos[i, b] += inc[a, b]
            elif x < lo[a]:
                for b in range(3):
                    pos[i, b] -= inc[a, b]


@njit(cache=True)
def make_images(pos, img, isrc, inv, g0, cap, isper, lo, length, inc, reach):
    """Append the periodic images of the real particles (scanned in idp order, so the result does not depend on
    the storage order) starting at index ``g0``: their positions, ``img = 1`` and ``isrc[g]`` = the slot of the
    real particle an image stands for (also for images of images), from which
    :meth:`solver.state.Particles.copy_images` copies every other field. Returns the end index, or -1 if ``cap``
    is too small."""
    g = g0
    # pass 0 takes the reals (in idp order); later axes also take the images made so far (corners)
    for a in range(3):
        if not isper[a]:
            continue
        lo_a = lo[a]
        hi_a = lo[a] + length[a]
        gend = g
        nsrc = inv.shape[0] + (gend - g0)
        for s in range(nsrc):
            if s < inv.shape[0]:
                i = inv[s]
                if i < 0:
                    continue
            else:
                i = g0 + (s - inv.shape[0])
            x = pos[i, a]
            for side in range(2):
                if side == 0:
                    if x >= lo_a + reach:
                        continue
                    sign = -1.0     # near the lower face: image beyond the upper face (x - inc)
                else:
                    if x < hi_a - reach:
                        continue
                    sign = 1.0      # near the upper face: image below the lower face (x + inc)
                if g >= cap:
                    return -1
                for b in range(3):
                    pos[g, b] = pos[i, b] + sign * inc[a, b]
                isrc[g] = i if i < g0 else isrc[i]
                img[g] = 1
                g += 1
    return g
