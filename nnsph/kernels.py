"""SPH smoothing kernels: Wendland C2 and the cubic spline, 2D and 3D, support 2h.

Every kernel is given by two scalar functions of the distance r (``q = r/h``):

- ``W(r)``: the kernel value [1/m^D];
- ``F(r) = (1/r) dW/dr`` [1/m^(D+2)], so that the gradient is ``grad_i W_ij = F(r_ij) * x_ij`` (x_ij = x_i - x_j).
  F < 0 inside the support.

Formulas (DualSPHysics ``FunSphKernel.h``, docs/references.md §D2.2):

- Wendland C2 (Wendland 1995; Dehnen & Aly 2012): W = α_D (1 - q/2)^4 (2q + 1) for q ≤ 2, with
  α_2 = 7/(4π h²), α_3 = 21/(16π h³). dW/dq = -5 α_D q (1 - q/2)^3, hence F = -5 α_D (1 - q/2)^3 / h².
- Cubic spline (Monaghan & Lattanzio 1985): W = α_D (1 - 1.5q² + 0.75q³) for q ≤ 1 and α_D/4 (2 - q)³ for
  1 < q ≤ 2, with α_2 = 10/(7π h²), α_3 = 1/(π h³). F = α_D(-3 + 2.25q)/h² (q ≤ 1), -0.75 α_D (2 - q)²/(h r) (q > 1).
  With its tensile correction (Monaghan 2000): f_ij = (W(r)/W(Δp))^4, Δp = h/1.5 (DualSPHysics' choice), adding
  f_ij [P_i/ρ_i² R_i + P_j/ρ_j² R_j] to the pressure term, R = 0.01 for P > 0 and -0.2 for P < 0.

The kernel is selected once at start-up by an integer (:data:`CUBIC` = 1, :data:`WENDLAND` = 2, the values of the
``Kernel`` parameter); the force pass receives it as a compile-time literal, so the selection costs nothing per
pair. ``kernel_w`` / ``kernel_f`` take the constants of :func:`kernel_constants`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CUBIC = 1
WENDLAND = 2
KERNEL_NAMES = {CUBIC: "cubic spline", WENDLAND: "Wendland C2"}


def alpha(kind: int, dim: int, h: float) -> float:
    """Normalisation α_D of the kernel [1/m^D]."""
    if kind == WENDLAND:
        return (7.0 / (4.0 * math.pi * h * h)) if dim == 2 else (21.0 / (16.0 * math.pi * h ** 3))
    if kind == CUBIC:
        return (10.0 / (7.0 * math.pi * h * h)) if dim == 2 else (1.0 / (math.pi * h ** 3))
    raise ValueError(f"unknown kernel {kind}")


def kernel_constants(kind: int, dim: int, h: float) -> np.ndarray:
    """Constants used by :func:`kernel_w` / :func:`kernel_f`:
    ``[h, α, 1/W(Δp) (cubic tensile correction, 0 for Wendland), 1/h, F prefactor]`` with the prefactor
    -5α/h² (Wendland) or α/h² (cubic), so that the force pass needs no division for the kernel."""
    a = alpha(kind, dim, h)
    if kind == CUBIC:
        q = 1.0 / 1.5
        wdp = a * (1.0 - 1.5 * q * q + 0.75 * q ** 3)
        return np.array([h, a, 1.0 / wdp, 1.0 / h, a / (h * h)])
    return np.array([h, a, 0.0, 1.0 / h, -5.0 * a / (h * h)])


@njit(cache=True, inline="always")
def wendland_w(r, h, a):
    """Wendland C2 value W(r) (α_D = ``a``)."""
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    t2 = t * t
    return a * t2 * t2 * (2.0 * q + 1.0)


@njit(cache=True, inline="always")
def wendland_f(r, h, a):
    """Wendland C2 F(r) = (1/r) dW/dr = -5 α (1 - q/2)^3 / h²."""
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return -5.0 * a * t * t * t / (h * h)


@njit(cache=True, inline="always")
def cubic_w(r, h, a):
    """Cubic-spline value W(r)."""
    q = r / h
    if q >= 2.0:
        return 0.0
    if q <= 1.0:
        return a * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    t = 2.0 - q
    return 0.25 * a * t * t * t


@njit(cache=True, inline="always")
def cubic_f(r, h, a):
    """Cubic-spline F(r) = (1/r) dW/dr."""
    q = r / h
    if q >= 2.0:
        return 0.0
    if q <= 1.0:
        return a * (-3.0 + 2.25 * q) / (h * h)
    t = 2.0 - q
    return -0.75 * a * t * t / (h * r)


@njit(cache=True, inline="always")
def kernel_w(kind, r, kc):
    """W(r) of kernel ``kind`` with constants ``kc`` from :func:`kernel_constants`."""
    if kind == WENDLAND:
        return wendland_w(r, kc[0], kc[1])
    return cubic_w(r, kc[0], kc[1])


@njit(cache=True, inline="always")
def kernel_f(kind, r, kc):
    """F(r) = (1/r) dW/dr of kernel ``kind`` (the same values as :func:`wendland_f` / :func:`cubic_f`, written
    with the precomputed 1/h and prefactor)."""
    q = r * kc[3]
    if q >= 2.0:
        return 0.0
    if kind == WENDLAND:
        t = 1.0 - 0.5 * q
        return kc[4] * t * t * t
    if q <= 1.0:
        return kc[4] * (-3.0 + 2.25 * q)
    t = 2.0 - q
    return -0.75 * kc[4] * t * t / q


@njit(cache=True, inline="always")
def tensile_factor(kind, r, kc):
    """Monaghan's f_ij = (W(r)/W(Δp))^4 for the cubic spline; 0 for Wendland (no tensile correction)."""
    if kind == CUBIC:
        f = cubic_w(r, kc[0], kc[1]) * kc[2]
        f2 = f * f
        return f2 * f2
    return 0.0


def laplacian_lattice_factor(kind: int, dim: int, h: float, dp: float) -> float:
    """c = -(1/D) Σ_j V F(r_ij) r_ij² over the nodes of the regular lattice of spacing dp (V = dp^D).

    The continuous integral is exactly 1; on the lattice the sum falls short (c = 0.992 for Wendland at
    h = √2·dp), and so does the Morris viscous operator, whose consistency for a quadratic velocity field is
    this sum. The solver divides the laminar term by c, i.e. normalises the SPH Laplacian with the initial
    particle lattice, as MPS does with its reference number density (Koshizuka & Oka 1996)."""
    n = int(math.ceil(2.0 * h / dp)) + 1
    k = np.arange(-n, n + 1) * dp
    grids = np.meshgrid(*([k] * dim), indexing="ij")
    r = np.sqrt(sum(g * g for g in grids)).ravel()
    r = r[(r > 0) & (r < 2.0 * h)]
    return float(-(f_numpy(kind, dim, h, r) * r * r).sum() * dp ** dim / dim)


def laplacian_stability_limit(kind: int, dim: int, h: float, dp: float) -> float:
    """Largest stable explicit step of the (normalised) Morris operator for ν = 1, from its highest-frequency
    (checkerboard) mode on the lattice: dt_max·ν/h² (0.31 for Wendland at h = √2·dp in 2D). Both integrators are
    second-order Runge-Kutta-like for the viscous term, stable for dt ≤ 2/λ_max."""
    n = int(math.ceil(2.0 * h / dp)) + 1
    k = np.arange(-n, n + 1)
    grids = np.meshgrid(*([k] * dim), indexing="ij")
    idx = np.stack([g.ravel() for g in grids], axis=1)
    r = np.sqrt((idx.astype(float) ** 2).sum(axis=1)) * dp
    sel = (r > 0) & (r < 2.0 * h)
    f = f_numpy(kind, dim, h, r[sel]) / laplacian_lattice_factor(kind, dim, h, dp)
    parity = idx[sel].sum(axis=1) % 2
    lam = -(2.0 * f * dp ** dim * 2.0 * parity).sum()     # K = 2ν/ρ, m/ρ = dp^D; (1 - cos π·Σk) = 2 for odd
    return float(2.0 / lam / h ** 2)


def w_numpy(kind: int, dim: int, h: float, r: np.ndarray) -> np.ndarray:
    """Vectorised W(r) for tests and post-processing (same formulas, plain NumPy)."""
    r = np.asarray(r, dtype=float)
    a = alpha(kind, dim, h)
    q = r / h
    if kind == WENDLAND:
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return a * t ** 4 * (2.0 * q + 1.0)
    return np.where(q <= 1.0, a * (1.0 - 1.5 * q ** 2 + 0.75 * q ** 3),
                    np.where(q < 2.0, 0.25 * a * np.clip(2.0 - q, 0.0, None) ** 3, 0.0))


def f_numpy(kind: int, dim: int, h: float, r: np.ndarray) -> np.ndarray:
    """Vectorised F(r) = (1/r) dW/dr."""
    r = np.asarray(r, dtype=float)
    a = alpha(kind, dim, h)
    q = r / h
    if kind == WENDLAND:
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return -5.0 * a * t ** 3 / h ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        outer = np.where(q < 2.0, -0.75 * a * np.clip(2.0 - q, 0.0, None) ** 2 / (h * r), 0.0)
    return np.where(q <= 1.0, a * (-3.0 + 2.25 * q) / h ** 2, outer)
