"""The rheology law: Herschel-Bulkley-Papanastasiou (HBP) apparent viscosity, with the bi-viscosity variant.

This module is THE law of nnsph: the solver's Numba kernels call :func:`eta_app` per particle/pair, and the
post-processing reference (:mod:`postprocess.analytic`) builds its exact regularised profiles from the same
:func:`stress`. Everything here is a pure function of floats (Numba ``njit``, callable from Python).

**Shear rate.** γ̇ = sqrt(2 D:D) with D = ½(∇v + ∇vᵀ) the strain-rate tensor, so that γ̇ = |du/dy| in simple shear
(the standard convention of Papanastasiou 1987 and of nearly all the literature; ``docs/references.md`` §0).
:func:`shear_rate_from_gradient` uses the *full* symmetric part D, not its deviator: for an incompressible flow
(tr D = 0) the two coincide. In weakly compressible SPH the full D also reads the volumetric rate of the density
noise; the deviator would remove an isotropic compression but only part of a uniaxial one (a factor √2 on the
plug noise of the Lapillonne cases, docs/rheology.md "Pair viscosity"), so the standard convention is kept.
(DualSPHysics v5.0 uses the deviator, and |D| = sqrt(½D:D) = γ̇/2 in its SPH branch.)

**Law** (Herschel & Bulkley 1926, Kolloid-Z. 39:291; regularised by Papanastasiou 1987, J. Rheol. 31:385):

    η(γ̇) = K γ̇^(n−1) + τ_y (1 − exp(−m γ̇)) / γ̇,        τ = T(γ̇) = η γ̇ = K γ̇ⁿ + τ_y (1 − exp(−m γ̇))

n = 1, τ_y = 0: Newtonian; n < 1 / n > 1: shear-thinning / -thickening power law; n = 1, τ_y > 0: Bingham-
Papanastasiou; otherwise Herschel-Bulkley-Papanastasiou. m → ∞ gives the ideal (Bingham / HB) law, m → 0 the
power law. The yield factor (1 − e^(−mγ̇))/γ̇ is evaluated with ``expm1`` and its series m(1 − mγ̇/2 + …) for
small mγ̇, so η(0) = K + m τ_y exactly for n = 1 (DualSPHysics evaluates it in float32, where it is 0 for
mγ̇ ≲ 6e-8; ``docs/references.md`` §D5 #7).

**Bi-viscosity** (O'Donovan & Tanner 1984, J. Non-Newtonian Fluid Mech. 15:75), selected by ``tau_max > 0``, with
DualSPHysics v5.0's semantics (``docs/references.md`` §D2.6) restated in the standard γ̇: the yield stress of
the model is τ_max (``tau_yield`` and ``m`` are not used, as in DualSPHysics), the yield branch is τ_max/γ̇, and the
switch is where it meets Bi_multi·K:

    γ̇_c = τ_max / (Bi_multi K)
    η = τ_max/γ̇ + K γ̇^(n−1)                      for γ̇ > γ̇_c   (τ = τ_max + K γ̇ⁿ)
    η = η_r = Bi_multi K + K γ̇_c^(n−1)           for γ̇ ≤ γ̇_c   (Newtonian plateau)

For n = 1 the plateau is DualSPHysics' (Bi_multi + 1)·K and the law is O'Donovan & Tanner's. For n ≠ 1
DualSPHysics' plateau (Bi_multi + 1)·K would make η (and τ) jump at γ̇_c; nnsph takes the plateau equal to the
value just above the switch, so that η and τ are continuous for every n (a documented deviation).

**Viscosity cap.** η is finally limited to ``eta_cap``: η_app = min(η, eta_cap). The cap bounds the viscous time
step; :func:`default_eta_cap` gives the default, K + m τ_y for n ≤ 1 (for n = 1 this is exactly η(0), so the cap
never acts; for n < 1 it removes the divergence of K γ̇^(n−1) at rest, DualSPHysics/DualSPHysics#77 on GitHub, making the law
Newtonian with viscosity K + m τ_y below the rate where η reaches it), and no cap (+∞) for n > 1 and for the
bi-viscosity law, which are bounded at rest already (a cap K + m τ_y would clip genuine shear-thickening at
high rates). The cap is part of the law: the analytic reference uses the same one.

**Units.** The law is homogeneous of degree one in (K, τ_y, τ_max, eta_cap): with kinematic K (``visco``, m²/s
for n = 1) and specific stresses (``tau_yield``, ``tau_max``, m²/s²) it returns the kinematic η (m²/s) and the
specific stress τ/ρ; with dynamic K [Pa·sⁿ] and stresses [Pa] it returns Pa·s and Pa.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .errors import NnsphError

#: below this m·γ̇ the yield factor uses its series (relative truncation error < 1e-24)
_SERIES_X = 1e-8


@numba.njit(cache=True)
def yield_factor(shear_rate: float, m: float) -> float:
    """(1 − exp(−m γ̇)) / γ̇ [s], the Papanastasiou factor: → m as γ̇ → 0, → 1/γ̇ as m → ∞, 0 for m = 0."""
    g = abs(shear_rate)
    if m == 0.0:
        return 0.0
    if math.isinf(m):
        return 1.0 / g if g > 0.0 else math.inf
    x = m * g
    if x < _SERIES_X:
        return m * (1.0 - 0.5 * x)
    return -math.expm1(-x) / g


@numba.njit(cache=True)
def power_term(shear_rate: float, K: float, n: float) -> float:
    """K γ̇^(n−1) with its limits at γ̇ = 0: K (n = 1), 0 (n > 1), +∞ (n < 1, K > 0)."""
    g = abs(shear_rate)
    if n == 1.0 or K == 0.0:
        return K
    if g == 0.0:
        return math.inf if n < 1.0 else 0.0
    return K * g ** (n - 1.0)


@numba.njit(cache=True)
def biviscous_switch(K: float, tau_max: float, bi_multi: float) -> float:
    """γ̇_c = τ_max/(Bi_multi K) [1/s], where the bi-viscosity yield branch τ_max/γ̇ meets Bi_multi·K."""
    return tau_max / (bi_multi * K)


@numba.njit(cache=True)
def eta_app(shear_rate: float, K: float, tau_y: float, m: float, n: float, tau_max: float, bi_multi: float,
            eta_cap: float) -> float:
    """Apparent viscosity of the HBP / bi-viscosity law (module docstring): η = min(η_law(γ̇), eta_cap).

    ``shear_rate`` γ̇ = sqrt(2 D:D) [1/s] (its sign is ignored); ``K`` consistency (kinematic, m²/s for n = 1);
    ``tau_y`` specific yield stress [m²/s²]; ``m`` Papanastasiou exponent [s] (``inf``: ideal law); ``n`` flow
    index; ``tau_max`` > 0 selects the bi-viscosity law with multiplier ``bi_multi``; ``eta_cap`` the viscosity
    cap (``inf``: none; see :func:`default_eta_cap`). Returns the kinematic apparent viscosity [m²/s].
    """
    g = abs(shear_rate)
    if tau_max > 0.0:
        gc = biviscous_switch(K, tau_max, bi_multi)
        if g <= gc:
            eta = bi_multi * K + power_term(gc, K, n)
        else:
            eta = tau_max / g + power_term(g, K, n)
    else:
        eta = power_term(g, K, n)
        if tau_y != 0.0:
            eta += tau_y * yield_factor(g, m)
    return min(eta, eta_cap)


@numba.njit(cache=True)
def stress(shear_rate: float, K: float, tau_y: float, m: float, n: float, tau_max: float, bi_multi: float,
           eta_cap: float) -> float:
    """Shear stress T(γ̇) = η_app(γ̇)·γ̇ (specific, m²/s², for kinematic inputs); odd in γ̇, T(0) = 0.

    Uncapped HBP: T = K γ̇ⁿ + τ_y (1 − e^(−mγ̇)), strictly increasing. (For the ideal law, m = ∞, T(0⁺) = τ_y.)
    """
    g = abs(shear_rate)
    if g == 0.0:
        return 0.0
    t = eta_app(g, K, tau_y, m, n, tau_max, bi_multi, eta_cap) * g
    return t if shear_rate >= 0.0 else -t


@numba.njit(cache=True)
def yielded(shear_rate: float, K: float, tau_y: float, m: float, n: float, tau_max: float, bi_multi: float,
            eta_cap: float) -> bool:
    """True where the material flows (not in the plug): τ = η_app γ̇ ≥ τ_y; bi-viscosity: γ̇ > γ̇_c.

    Without a yield stress (τ_y = 0, no τ_max) every state is yielded. For HBP, τ ≥ τ_y ⇔ K γ̇ⁿ ≥ τ_y e^(−mγ̇).
    """
    g = abs(shear_rate)
    if tau_max > 0.0:
        return g > biviscous_switch(K, tau_max, bi_multi)
    if tau_y <= 0.0:
        return True
    if g == 0.0:
        return False
    return eta_app(g, K, tau_y, m, n, tau_max, bi_multi, eta_cap) * g >= tau_y


@numba.njit(cache=True)
def eta_app_array(shear_rate, K: float, tau_y: float, m: float, n: float, tau_max: float, bi_multi: float,
                  eta_cap: float, out):
    """:func:`eta_app` over a 1D array ``shear_rate`` into ``out`` (same length); returns ``out``."""
    for i in range(shear_rate.shape[0]):
        out[i] = eta_app(shear_rate[i], K, tau_y, m, n, tau_max, bi_multi, eta_cap)
    return out


@numba.njit(cache=True)
def stress_array(shear_rate, K: float, tau_y: float, m: float, n: float, tau_max: float, bi_multi: float,
                 eta_cap: float, out):
    """:func:`stress` over a 1D array into ``out``; returns ``out``."""
    for i in range(shear_rate.shape[0]):
        out[i] = stress(shear_rate[i], K, tau_y, m, n, tau_max, bi_multi, eta_cap)
    return out


@numba.njit(cache=True)
def yielded_array(shear_rate, K: float, tau_y: float, m: float, n: float, tau_max: float, bi_multi: float,
                  eta_cap: float, out):
    """:func:`yielded` over a 1D array into the boolean ``out``; returns ``out``."""
    for i in range(shear_rate.shape[0]):
        out[i] = yielded(shear_rate[i], K, tau_y, m, n, tau_max, bi_multi, eta_cap)
    return out


@numba.njit(cache=True)
def shear_rate_from_gradient(grad) -> float:
    """γ̇ = sqrt(2 D:D) from a 3×3 velocity gradient ``grad[a, b] = ∂v_a/∂x_b`` [1/s].

    D = ½(∇v + ∇vᵀ) (the full symmetric part; see the module docstring). Simple shear u(y): γ̇ = |du/dy|.
    2D cases pass the gradient with zero y row/column.
    """
    return shear_rate_of(grad[0, 0], grad[0, 1], grad[0, 2], grad[1, 0], grad[1, 1], grad[1, 2], grad[2, 0],
                         grad[2, 1], grad[2, 2])


@numba.njit(cache=True, inline="always")
def shear_rate_of(gxx, gxy, gxz, gyx, gyy, gyz, gzx, gzy, gzz) -> float:
    """:func:`shear_rate_from_gradient` from the nine components g_ab = ∂v_a/∂x_b (no array: for hot loops)."""
    dxy = 0.5 * (gxy + gyx)
    dxz = 0.5 * (gxz + gzx)
    dyz = 0.5 * (gyz + gzy)
    return math.sqrt(2.0 * (gxx * gxx + gyy * gyy + gzz * gzz + 2.0 * (dxy * dxy + dxz * dxz + dyz * dyz)))


# -- Python-side helpers (parameters, defaults, conventions) ----------------------------------------------------

def default_eta_cap(K: float, tau_y: float, m: float, n: float, tau_max: float = 0.0,
                    bi_multi: float = 0.0) -> float:
    """The default viscosity cap of a phase (module docstring): K + m τ_y for n ≤ 1, +∞ for n > 1 or bi-viscosity.

    Same units as K (kinematic in, kinematic out). With m = ∞ (ideal law, analytic use only) the cap is +∞.
    """
    if tau_max > 0.0 or n > 1.0 or math.isinf(m):
        return math.inf
    cap = K + (m * tau_y if tau_y != 0.0 else 0.0)
    return cap if cap > 0.0 else math.inf


def check_law(K: float, tau_y: float, m: float, n: float, tau_max: float = 0.0, bi_multi: float = 0.0,
              eta_cap: float = math.inf, where: str = "rheology") -> None:
    """Raise :class:`NnsphError` (one line, prefixed by ``where``) for parameters outside the law's domain."""
    def bad(msg):
        raise NnsphError(f"{where}: {msg}")

    vals = dict(K=K, tau_y=tau_y, m=m, n=n, tau_max=tau_max, bi_multi=bi_multi)
    for k, v in vals.items():
        if not (isinstance(v, (int, float, np.floating, np.integer)) and not math.isnan(v)):
            bad(f"{k}={v!r} is not a number")
    if K < 0 or tau_y < 0 or m < 0 or tau_max < 0:
        bad(f"K, tau_yield, HBP_m and tau_max must be >= 0 (K={K}, tau_yield={tau_y}, HBP_m={m}, "
            f"tau_max={tau_max})")
    if not n > 0:
        bad(f"HBP_n must be > 0 (got {n})")
    if tau_max > 0 and not (bi_multi > 0 and K > 0):
        bad(f"tau_max={tau_max} needs Bi_multi > 0 and visco > 0 (got Bi_multi={bi_multi}, visco={K})")
    if not eta_cap > 0:
        bad(f"viscosity cap must be > 0 (got {eta_cap})")


def dsph_sph_equivalent(K: float, m: float, n: float) -> tuple[float, float]:
    """Standard-convention (K, m) that reproduce DualSPHysics v5.0's SPH-gradient branch (docs/references.md §0).

    DualSPHysics evaluates η with |D| = γ̇/2: τ = 2^(1−n) K γ̇ⁿ + τ_y (1 − e^(−m γ̇/2)). The same stress in the
    standard convention has K' = 2^(1−n) K and m' = m/2 (τ_y unchanged). Use it to compare with DualSPHysics
    results (the ``*_dsph50`` reference columns).
    """
    return 2.0 ** (1.0 - n) * K, 0.5 * m


def phase_law(phase, eta_cap: float | None = None) -> tuple[float, float, float, float, float, float, float]:
    """The positional law arguments ``(K, tau_y, m, n, tau_max, bi_multi, eta_cap)`` of a :class:`nnsph.case.Phase`
    (kinematic/specific, as stored), with the default cap when ``eta_cap`` is None or 0 (the ``ViscoCap`` rule).
    """
    K, ty, m, n = float(phase.visco), float(phase.tau_yield), float(phase.hbp_m), float(phase.hbp_n)
    tmax, bm = float(phase.tau_max), float(phase.bi_multi)
    cap = default_eta_cap(K, ty, m, n, tmax, bm) if not eta_cap else float(eta_cap)
    return K, ty, m, n, tmax, bm, cap


def eta_app_np(shear_rate, K, tau_y, m, n, tau_max=0.0, bi_multi=0.0, eta_cap=math.inf) -> np.ndarray:
    """NumPy convenience: :func:`eta_app` over an array of any shape (float64 copy)."""
    g = np.asarray(shear_rate, dtype=np.float64)
    flat = np.ascontiguousarray(g.ravel())
    out = eta_app_array(flat, float(K), float(tau_y), float(m), float(n), float(tau_max), float(bi_multi),
                        float(eta_cap), np.empty_like(flat))
    return out.reshape(g.shape)


def stress_np(shear_rate, K, tau_y, m, n, tau_max=0.0, bi_multi=0.0, eta_cap=math.inf) -> np.ndarray:
    """NumPy convenience: :func:`stress` over an array of any shape."""
    g = np.asarray(shear_rate, dtype=np.float64)
    flat = np.ascontiguousarray(g.ravel())
    out = stress_array(flat, float(K), float(tau_y), float(m), float(n), float(tau_max), float(bi_multi),
                       float(eta_cap), np.empty_like(flat))
    return out.reshape(g.shape)


def yielded_np(shear_rate, K, tau_y, m, n, tau_max=0.0, bi_multi=0.0, eta_cap=math.inf) -> np.ndarray:
    """NumPy convenience: :func:`yielded` over an array of any shape."""
    g = np.asarray(shear_rate, dtype=np.float64)
    flat = np.ascontiguousarray(g.ravel())
    out = yielded_array(flat, float(K), float(tau_y), float(m), float(n), float(tau_max), float(bi_multi),
                        float(eta_cap), np.empty(flat.shape, np.bool_))
    return out.reshape(g.shape)
