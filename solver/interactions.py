"""The force pass: continuity, density diffusion, pressure, viscosity and shifting sums in one neighbour sweep.

For a pair i, j (x_ij = x_i - x_j, v_ij = v_i - v_j, r = |x_ij|, ∇_iW_ij = F(r) x_ij, η² = 0.01 h²):

- continuity (DualSPHysics NN form):   dρ_i/dt  = Σ_j m_j (v_ij·∇_iW_ij) ρ_i/ρ_j                        (+ D_i)
- pressure (Monaghan 1992):            dv_i/dt  = -Σ_j m_j [(P_i + P_j)/(ρ_i ρ_j) / c + T_ij] ∇_iW_ij + g
  with c the lattice factor of :func:`nnsph.kernels.laplacian_lattice_factor` (-Σ_lattice V F x⊗x = c I, 0.9922
  at h = √2·dp): exact for a linear pressure on the initial lattice (hydrostatic balance p = ρg(H - z))
  (T_ij = cubic-spline tensile correction, :mod:`nnsph.kernels`)
- artificial viscosity (Monaghan 1992), for v_ij·x_ij < 0:
                                       dv_i/dt -= Σ_j m_j Π_ij ∇_iW_ij,  Π_ij = -α c̄ h (v_ij·x_ij) / ((r²+η²) ρ̄_ij)
  with α = ``Visco`` (× ``ViscoBoundFactor`` for fluid–boundary pairs), c̄ = max(c_i, c_j), ρ̄ = (ρ_i + ρ_j)/2
- laminar viscosity (Morris, Fox & Zhu 1997, eq. 8 with μ = ρη):
                                       dv_i/dt += Σ_j m_j K_ij (x_ij·∇_iW_ij)/r² v_ij  (= m_j K_ij F v_ij),
  K_ij = 2 μ̄_ij/(ρ_i ρ_j) with μ̄ the mean of μ_i = ρ_i η_i and μ_j = ρ_j η_j chosen by ``ViscousAveraging``
  (:func:`pair_visc`); the default, harmonic, is K_ij = 4 η_i η_j / (ρ_i η_i + ρ_j η_j) (= 4ν/(ρ_i + ρ_j) for one
  Newtonian fluid: DualSPHysics' laminar term).
  K is symmetric, so momentum is conserved pair by pair. A boundary neighbour enters with its own (wall) velocity
  and the fluid's dynamic viscosity, μ_j = μ_i, i.e. η_j = η_i ρ_i/ρ_j (no-slip at the wall particles; with
  η_j = η_i a phase denser than the boundary's ρ0 would feel a wall drag 2ρ_j/(ρ_i + ρ_j) too small). The term
  is divided by the lattice factor c of :func:`nnsph.kernels.laplacian_lattice_factor` (exact for a quadratic
  field on the initial lattice).
- non-Newtonian phases (:mod:`nnsph.rheology` law): with the SPH gradient, η_i comes from the pre-pass
  :func:`rheology_pass` through ``eta``; with FDA (``VISC_MORRIS_FDA``) each side's law is evaluated at the pair
  shear rate :func:`fda_shear_rate` and enters K_ij as η_i, η_j (``VISC_STRESS_FDA`` likewise).
- stress divergence (``VISC_STRESS`` / ``VISC_STRESS_FDA``, ViscoTreatment 3): the pair stress σ_ij = 2μ̄_ij D'_ij
  of DualSPHysics' FDA ConstEq, with the finite-difference strain rate of the pair D_ij = sym(v_ij⊗x_ij)/r² (Shao &
  Lo 2003), its deviator D' = D - ⅓tr(D)I (Stokes' hypothesis, as DualSPHysics) and μ̄_ij the mean of
  ρ_iη_i and ρ_jη_j as in the Morris term:
                                       dv_i/dt += Σ_j m_j σ_ij·∇_iW_ij/(ρ_iρ_j)/c_s
                                                = Σ_j m_j K_ij F [½v_ij + ⅙x_ij(v_ij·x_ij)/r²]/c_s.
  η_i, η_j come from the pre-pass (SPH gradient) or from each side's law at the pair shear rate (FDA), exactly as
  for the Morris term; boundary neighbours enter the same way (wall velocity, μ_j = μ_i). The continuum limit of
  the sum is c_s·η[∇²v + (2/(3D+7))∇(∇·v)] with c_s = (3D+7)/(6(D+2)) (13/24 in 2D, 8/15 in 3D); dividing by
  the lattice value :func:`pair_stress_lattice_factor` (0.5320 at h = √2·dp) makes it exact for a quadratic shear
  field on the lattice. The per-particle form Σ_j m_j (S_i/ρ_i + S_j/ρ_j)·∇_iW_ij of DualSPHysics' SPH-gradient
  ConstEq is *not* used: that SPH derivative of an SPH derivative cannot see the row-alternating velocity mode (its
  SPH gradient vanishes identically on the lattice), so its steady state carries an odd-even ripple fixed only by
  the wall closure (docs/rheology.md, "Viscous operators in the solver").
- density diffusion (only between fluid particles of the same phase):
  DDT 1 (Molteni & Colagrossi 2009): D_i = Σ_j 2δh c̄ (ρ_i/ρ_j - 1) (x_ij·∇_iW_ij) m_j/(r²+η²)
  DDT 2, 3 (Fourtakas et al. 2019): D_i = -Σ_j 2δh c̄ [(ρ_j - ρ_i) - ρ^H_ij] (x_ij·∇_iW_ij) (m_j/ρ_j)/(r²+η²),
  with the hydrostatic difference ρ^H_ij = ρ_k[(1 - ρ_k g·x_ij / B_k)^(1/γ_k) - 1] of the phase k (g restricted to
  the non-periodic axes) evaluated by its series. DDT 1 and 2 are switched off for a particle that has a boundary
  neighbour; DDT 3 skips boundary neighbours only.
- shifting sums (Lind et al. 2012): ∇C_i = Σ_j (m_j/ρ_j) ∇_iW_ij and w_i = -Σ_j (m_j/ρ_j) x_ij·∇_iW_ij.

Boundary particles (DBC) get only the continuity sum, over fluid neighbours, with the fluid's phase mass.

Implementation: the symmetric half stencil (:mod:`solver.neighbours`) visits each pair once and adds the
contributions to *both* particles; each thread owns a contiguous range of cells and writes into its own buffers
(``bace[t]``, ``bar[t]``, ...), which :func:`reduce_forces` sums in a fixed order — the result is deterministic for a
given thread count. The kernel (Wendland / cubic) and the viscous operator (artificial / Morris) are compile-time
literals: choosing them costs nothing per pair, and each combination is compiled (and cached) only when used.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from nnsph import rheology
from nnsph.rheology import NO_STATE, shear_rate_of

from nnsph.kernels import CUBIC, WENDLAND, f_numpy, kernel_f, tensile_factor
from .neighbours import stencil_rows

VISC_ARTIFICIAL = 1
VISC_MORRIS = 2
#: Morris with the per-pair (FDA) velocity gradient and the law evaluated per pair (internal code, not a
#: DualSPHysics ViscoTreatment value)
VISC_MORRIS_FDA = 12
#: stress divergence (ViscoTreatment 3): the pair stress 2μ̄_ij D'_ij with η_i, η_j of the pre-pass (SPH gradient)
VISC_STRESS = 3
#: the same with each side's law at the pair shear rate (FDA gradient; internal code)
VISC_STRESS_FDA = 13


@njit(cache=True, inline="always")
def pow_series(s, a):
    """(1 + s)^a - 1, by its Taylor series for |s| < 1e-2 (relative error < s⁴ ≈ 1e-8), else by pow."""
    if -1e-2 < s < 1e-2:
        return a * s * (1.0 + (a - 1.0) * s * (0.5 + (a - 2.0) * s * (1.0 / 6.0 + (a - 3.0) * s / 24.0)))
    return (1.0 + s) ** a - 1.0


@njit(cache=True, inline="always")
def visc_artificial(dot, ir2e, h, alpha, cbar, rhosum, F, dx, dy, dz):
    """Artificial viscosity acceleration of i per unit mass of j (Monaghan 1992): -Π_ij ∇_iW_ij, with
    ``ir2e`` = 1/(r² + η²) and ``rhosum`` = ρ_i + ρ_j = 2ρ̄."""
    if dot >= 0.0:
        return 0.0, 0.0, 0.0
    pi_ij = -2.0 * alpha * cbar * h * dot * ir2e / rhosum
    s = -pi_ij * F
    return s * dx, s * dy, s * dz


#: ``ViscousAveraging``: the mean μ̄_ij of the two dynamic viscosities μ = ρη in a viscous pair (:func:`pair_visc`)
AVG_HARMONIC, AVG_ARITHMETIC, AVG_GEOMETRIC = 0, 1, 2


@njit(cache=True, inline="always")
def pair_visc(eta_i, eta_j, rho_i, rho_j, avg):
    """K_ij = 2 μ̄_ij/(ρ_i ρ_j) of the Morris and pair-stress operators [m²/s per kg/m³], from the kinematic η_i, η_j.

    μ̄_ij is the ``avg`` mean of μ_i = ρ_iη_i and μ_j = ρ_jη_j (GPUSPH's viscous averaging; all three equal μ for
    one uniform viscosity, and harmonic ≤ geometric ≤ arithmetic):

    - ``AVG_HARMONIC`` 2μ_iμ_j/(μ_i + μ_j): K = 4η_iη_j/(ρ_iη_i + ρ_jη_j); the series conductance of a material
      interface halfway between i and j, so the stress is continuous across two Newtonian layers (Cleary 1998,
      Appl. Math. Model. 22:981; Hu & Adams 2006, JCP 213:844);
    - ``AVG_ARITHMETIC`` (μ_i + μ_j)/2: K = (ρ_iη_i + ρ_jη_j)/(ρ_iρ_j), the form of Morris, Fox & Zhu 1997 eq. 8
      and of DualSPHysics' NN Morris term; inside one viscoplastic phase it does not let the yielded neighbours'
      low η soften the plug edge (docs/rheology.md, "Pair viscosity");
    - ``AVG_GEOMETRIC`` sqrt(μ_iμ_j): K = 2 sqrt(η_iη_j/(ρ_iρ_j)).
    """
    if avg == AVG_ARITHMETIC:
        return (rho_i * eta_i + rho_j * eta_j) / (rho_i * rho_j)
    if avg == AVG_GEOMETRIC:
        return 2.0 * math.sqrt(eta_i * eta_j / (rho_i * rho_j))
    den = rho_i * eta_i + rho_j * eta_j
    return 4.0 * eta_i * eta_j / den if den > 0.0 else 0.0


@njit(cache=True, inline="always")
def visc_morris(eta_i, eta_j, rho_i, rho_j, F, dvx, dvy, dvz, avg):
    """Morris laminar acceleration of i per unit mass of j: K_ij F v_ij (K_ij of :func:`pair_visc`).

    (x_ij·∇_iW_ij)/r² = F is finite at r = 0 for both kernels, so the η² = 0.01h² guard of DualSPHysics'
    (x·∇W)/(r² + η²) is not needed here; keeping it would lower the viscosity by 2 % at h = √2·dp."""
    s = pair_visc(eta_i, eta_j, rho_i, rho_j, avg) * F
    return s * dvx, s * dvy, s * dvz


#: rows of ``tab`` (per phase, last column = boundary) and entries of ``prm`` / ``iprm``
T_MASS, T_CS, T_RHO0, T_B, T_GAMMA, T_NU, T_R0B, T_IGAM = range(8)   # T_R0B = ρ0/B, T_IGAM = 1/γ
T_LAW = 8   # rows T_LAW..T_LAW+LAW_ROWS-1: the law column of each phase (nnsph.rheology.law_eta: kind, state, row)
# P_VNORM: 1/c of the viscous term; P_PNORM: 1/c of an SPH gradient — the pressure term and the velocity gradient of
# rheology_pass / implicit.sweep (the lattice consistency of Σ V F x⊗x)
P_ETA2, P_DDT, P_GX, P_GY, P_GZ, P_ALPHA, P_BFAC, P_VNORM, P_PNORM = range(9)
I_NPH, I_DDT, I_SHIFT, I_REACH, I_VAVG = range(5)


@njit(cache=True, inline="always")
def fda_shear_rate(dvx, dvy, dvz, dx, dy, dz, r2):
    """Pair shear rate γ̇_ij = sqrt(2 D:D) of the finite-difference gradient (∇v)_ab = dv_a x_b / r² (Shao & Lo
    2003), D = ½(∇v + ∇vᵀ): 2 D:D = |dv|²/r² + (dv·x)²/r⁴ (simple shear across the pair: γ̇ = |du/dz|)."""
    dot = dvx * dx + dvy * dy + dvz * dz
    return math.sqrt((dvx * dvx + dvy * dvy + dvz * dvz) / r2 + dot * dot / (r2 * r2))


@njit(cache=True, inline="always")
def law_eta(tab, k, gd):
    """η of phase ``k`` at shear rate ``gd`` from the law rows of ``tab`` (the dispatch
    :func:`nnsph.rheology.law_eta`), for laws without per-particle state (the FDA pair evaluation)."""
    return rheology.law_eta(tab, T_LAW, k, gd, NO_STATE, 0)


@njit(inline="always")
def _force_body(KERNEL, VISC, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                bace, bar, bdd, bflag, bsh, bvdt, rows):
    """One sweep over all pairs; see the module docstring. Writes the per-thread buffers (zeroed here).

    ``KERNEL`` and ``VISC`` are constants of each compiled variant (:data:`FORCE_PASSES`)."""
    nph = iprm[I_NPH]
    reach = iprm[I_REACH]
    rs = rows[0]
    re = rows[1]
    ddt_mode = iprm[I_DDT]
    shift_mode = iprm[I_SHIFT]
    vavg = iprm[I_VAVG]
    eta2 = prm[P_ETA2]
    ddt_coef = prm[P_DDT]
    gdx = prm[P_GX]
    gdy = prm[P_GY]
    gdz = prm[P_GZ]
    visc_alpha = prm[P_ALPHA]
    visc_bfac = prm[P_BFAC]
    vnorm = prm[P_VNORM]
    pnorm = prm[P_PNORM]
    pmass = tab[T_MASS]
    pcs = tab[T_CS]
    prho0 = tab[T_RHO0]
    pr0b = tab[T_R0B]
    pigam = tab[T_IGAM]
    nthreads = tcell.shape[0] - 1
    h = kc[0]
    r2max = 4.0 * h * h
    shifting = shift_mode > 0
    for t in prange(nthreads):
        for i in range(m):
            bace[t, i, 0] = 0.0
            bace[t, i, 1] = 0.0
            bace[t, i, 2] = 0.0
            bar[t, i] = 0.0
            bdd[t, i] = 0.0
            bflag[t, i] = 0
        if shifting:
            for i in range(m):
                for a in range(4):
                    bsh[t, i, a] = 0.0
        vdtmax = 0.0
        etamax = 0.0
        for c in range(tcell[t], tcell[t + 1]):
            i0 = cbeg[c]
            i1 = cbeg[c + 1]
            if i0 == i1:
                continue
            nrows = stencil_rows(c, n, reach, cbeg, rs[t], re[t])
            for i in range(i0, i1):
                pi = ph[i]
                bi = pi == nph
                gi = img[i] != 0
                xi = pos[i, 0]
                yi = pos[i, 1]
                zi = pos[i, 2]
                vxi = np.float64(vel[i, 0])
                vyi = np.float64(vel[i, 1])
                vzi = np.float64(vel[i, 2])
                rhoi = rho[i]
                irhoi = 1.0 / rhoi
                pri = np.float64(press[i])
                etai = np.float64(eta[i])
                mi = pmass[pi]
                ci = pcs[pi]
                ax = 0.0
                ay = 0.0
                az = 0.0
                ari = 0.0
                ddi = 0.0
                flagi = 0
                gxi = 0.0
                gyi = 0.0
                gzi = 0.0
                wi = 0.0
                tci = 0.0
                if KERNEL == CUBIC:
                    tci = pri * irhoi * irhoi * (0.01 if pri > 0.0 else -0.2)
                for row in range(nrows):
                    js = i + 1 if row == 0 else rs[t, row]
                    je = re[t, row]
                    for j in range(js, je):
                        dx = xi - pos[j, 0]
                        dy = yi - pos[j, 1]
                        dz = zi - pos[j, 2]
                        r2 = dx * dx + dy * dy + dz * dz
                        if r2 >= r2max or r2 < 1e-18:
                            continue
                        pj = ph[j]
                        bj = pj == nph
                        if bi and bj:
                            continue
                        gj = img[j] != 0
                        if gi and gj:
                            continue
                        r = math.sqrt(r2)
                        F = kernel_f(KERNEL, r, kc)
                        dvx = vxi - vel[j, 0]
                        dvy = vyi - vel[j, 1]
                        dvz = vzi - vel[j, 2]
                        dot = dvx * dx + dvy * dy + dvz * dz
                        rhoj = rho[j]
                        irhoj = 1.0 / rhoj
                        ir2e = 1.0 / (r2 + eta2)
                        mj = pmass[pj]
                        vdw = dot * F
                        # continuity
                        if not gi:
                            ari += mj * vdw * rhoi * irhoj
                        if not gj:
                            bar[t, j] += mi * vdw * rhoj * irhoi
                        vd = dot * ir2e
                        if vd > vdtmax:
                            vdtmax = vd
                        if bi or bj:
                            if not gi:
                                flagi = 1
                            if not gj:
                                bflag[t, j] = 1
                        # momentum (fluid sides only)
                        prj = np.float64(press[j])
                        pfac = (pri + prj) * irhoi * irhoj * pnorm
                        if KERNEL == CUBIC:
                            tcj = prj * irhoj * irhoj * (0.01 if prj > 0.0 else -0.2)
                            pfac += tensile_factor(KERNEL, r, kc) * (tci + tcj)
                        fx = pfac * F * dx
                        fy = pfac * F * dy
                        fz = pfac * F * dz
                        if VISC == VISC_ARTIFICIAL:
                            cbar = ci if ci > pcs[pj] else pcs[pj]
                            alpha = visc_alpha * visc_bfac if (bi or bj) else visc_alpha
                            qx, qy, qz = visc_artificial(dot, ir2e, h, alpha, cbar, rhoi + rhoj, F, dx, dy, dz)
                            fx -= qx
                            fy -= qy
                            fz -= qz
                        else:
                            if VISC == VISC_MORRIS_FDA or VISC == VISC_STRESS_FDA:
                                # η of each side's law at the pair shear rate (boundary side: the fluid's)
                                gij = fda_shear_rate(dvx, dvy, dvz, dx, dy, dz, r2)
                                if bi:
                                    etaj = law_eta(tab, pj, gij)
                                    etaii = etaj
                                else:
                                    etaii = law_eta(tab, pi, gij)
                                    etaj = etaii if (bj or pj == pi) else law_eta(tab, pj, gij)
                                if etaii > etamax:
                                    etamax = etaii
                                if etaj > etamax:
                                    etamax = etaj
                            else:
                                etaj = etai if bj else np.float64(eta[j])
                                etaii = etaj if bi else etai
                            # the wall side carries the fluid's dynamic viscosity μ = ρη (a boundary particle's
                            # ρ is near the reference ρ0, not the phase's ρ_k): η_wall = η_fluid·ρ_fluid/ρ_wall
                            if bj:
                                etaj = etaii * rhoi * irhoj
                            elif bi:
                                etaii = etaj * rhoj * irhoi
                            if VISC == VISC_STRESS or VISC == VISC_STRESS_FDA:
                                # pair stress: D'_ij·x_ij = ½v_ij + ⅙x_ij (v_ij·x_ij)/r² in place of v_ij
                                pv = dot / (6.0 * r2)
                                qx, qy, qz = visc_morris(etaii, etaj, rhoi, rhoj, vnorm * F, 0.5 * dvx + pv * dx,
                                                         0.5 * dvy + pv * dy, 0.5 * dvz + pv * dz, vavg)
                            else:
                                qx, qy, qz = visc_morris(etaii, etaj, rhoi, rhoj, vnorm * F, dvx, dvy, dvz, vavg)
                            fx -= qx
                            fy -= qy
                            fz -= qz
                        # fx is now the "force" f with dv_i/dt = -m_j f and dv_j/dt = +m_i f
                        if not bi and not gi:
                            ax -= mj * fx
                            ay -= mj * fy
                            az -= mj * fz
                        if not bj and not gj:
                            bace[t, j, 0] += mi * fx
                            bace[t, j, 1] += mi * fy
                            bace[t, j, 2] += mi * fz
                        # density diffusion
                        if ddt_mode != 0 and not bi and not bj and pi == pj:
                            base = ddt_coef * ci * F * r2 * ir2e
                            if ddt_mode == 1:
                                di = base * (rhoi * irhoj - 1.0) * mj
                                dj = base * (rhoj * irhoi - 1.0) * mi
                            else:
                                r0 = prho0[pi]
                                s = -pr0b[pi] * (gdx * dx + gdy * dy + gdz * dz)
                                ig = pigam[pi]
                                di = -base * ((rhoj - rhoi) - r0 * pow_series(s, ig)) * mj * irhoj
                                dj = -base * ((rhoi - rhoj) - r0 * pow_series(-s, ig)) * mi * irhoi
                            if not gi:
                                ddi += di
                            if not gj:
                                bdd[t, j] += dj
                        # shifting sums
                        if shifting:
                            use_i = not bi and not gi and (not bj or shift_mode == 3)
                            use_j = not bj and not gj and (not bi or shift_mode == 3)
                            if not bi and not bj and pi != pj:
                                # different phases: the heavier particle ignores the lighter one
                                if mi > mj:
                                    use_i = False
                                elif mj > mi:
                                    use_j = False
                            if use_i:
                                vj = mj * irhoj
                                gxi += vj * F * dx
                                gyi += vj * F * dy
                                gzi += vj * F * dz
                                wi -= vj * F * r2
                            if use_j:
                                vi = mi * irhoi
                                bsh[t, j, 0] -= vi * F * dx
                                bsh[t, j, 1] -= vi * F * dy
                                bsh[t, j, 2] -= vi * F * dz
                                bsh[t, j, 3] -= vi * F * r2
                if not gi:
                    bace[t, i, 0] += ax
                    bace[t, i, 1] += ay
                    bace[t, i, 2] += az
                    bar[t, i] += ari
                    bdd[t, i] += ddi
                    if flagi:
                        bflag[t, i] = 1
                    if shifting:
                        bsh[t, i, 0] += gxi
                        bsh[t, i, 1] += gyi
                        bsh[t, i, 2] += gzi
                        bsh[t, i, 3] += wi
        bvdt[t, 0] = vdtmax
        bvdt[t, 1] = etamax


_VISC_NAMES = {VISC_ARTIFICIAL: "artificial", VISC_MORRIS: "morris", VISC_MORRIS_FDA: "morrisfda",
               VISC_STRESS: "stress", VISC_STRESS_FDA: "stressfda"}


def _variant(kernel, visc):
    return f"force_pass_{'wendland' if kernel == WENDLAND else 'cubic'}_{_VISC_NAMES[visc]}"


#: fast-math flags of the force pass: FMA contraction, reciprocal and reassociation; no "no-NaN/no-Inf"
#: assumption, so non-finite values still propagate to the checks of the integrator
FASTMATH = {"contract", "arcp", "nsz", "reassoc"}


# One compiled (and cached) function per kernel × viscous operator; the run picks one at start-up.
@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_wendland_artificial(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                                   bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(WENDLAND, VISC_ARTIFICIAL, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_cubic_artificial(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                                bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(CUBIC, VISC_ARTIFICIAL, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_wendland_morris(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                               bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(WENDLAND, VISC_MORRIS, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_cubic_morris(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                            bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(CUBIC, VISC_MORRIS, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_wendland_morrisfda(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                                  bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(WENDLAND, VISC_MORRIS_FDA, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_cubic_morrisfda(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                               bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(CUBIC, VISC_MORRIS_FDA, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_wendland_stress(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                               bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(WENDLAND, VISC_STRESS, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_cubic_stress(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                            bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(CUBIC, VISC_STRESS, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_wendland_stressfda(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                                  bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(WENDLAND, VISC_STRESS_FDA, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def force_pass_cubic_stressfda(pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab, prm, iprm,
                               bace, bar, bdd, bflag, bsh, bvdt, rows):
    _force_body(CUBIC, VISC_STRESS_FDA, pos, vel, rho, press, eta, sten, ph, img, m, cbeg, n, tcell, kc, tab,
                prm, iprm, bace, bar, bdd, bflag, bsh, bvdt, rows)


FORCE_PASSES = {(k, v): globals()[_variant(k, v)] for k in (WENDLAND, CUBIC)
                for v in (VISC_ARTIFICIAL, VISC_MORRIS, VISC_MORRIS_FDA, VISC_STRESS, VISC_STRESS_FDA)}


def select_viscous_operator(visco_treatment: int, fda: bool) -> int:
    """The internal operator code for a ViscoTreatment (1 artificial, 2 Morris, 3 stress) and velocity-gradient
    scheme (``fda``: the law per pair, else per particle from :func:`rheology_pass`)."""
    if fda and visco_treatment == VISC_MORRIS:
        return VISC_MORRIS_FDA
    if fda and visco_treatment == VISC_STRESS:
        return VISC_STRESS_FDA
    return visco_treatment


def pair_stress_lattice_factor(kind: int, dim: int, h: float, dp: float) -> float:
    """c_s = -Σ_j V F(r_ij) z_ij² (½ + ⅙ x_ij²/r_ij²) over the nodes of the regular lattice (V = dp^D): the
    response of the un-normalised pair-stress operator Σ_j V F D'_ij·x_ij (D' the deviatoric pair strain rate) to
    the shear field u = z², whose exact value is 1. The continuous integral is ½ + 1/(6(D+2)) = 13/24 in 2D, 8/15
    in 3D; the stress operator is divided by c_s, as the Morris term is by
    :func:`nnsph.kernels.laplacian_lattice_factor`."""
    n = int(math.ceil(2.0 * h / dp)) + 1
    k = np.arange(-n, n + 1) * dp
    grids = np.meshgrid(*([k] * dim), indexing="ij")
    x = grids[0].ravel()
    z = grids[-1].ravel()
    r2 = sum(g * g for g in grids).ravel()
    sel = (r2 > 0) & (r2 < 4.0 * h * h)
    f = f_numpy(kind, dim, h, np.sqrt(r2[sel]))
    return float(-(f * z[sel] ** 2 * (0.5 + x[sel] ** 2 / (6.0 * r2[sel]))).sum() * dp ** dim)


def select_force_pass(kernel: int, visc: int):
    """The compiled force pass for a kernel (:mod:`nnsph.kernels`) and viscous operator."""
    return FORCE_PASSES[(kernel, visc)]


@njit(cache=True, parallel=True)
def reduce_forces(bace, bar, bdd, bflag, bsh, m, ph, img, vel, nph, gravity, dim, ddt_mode, shift_mode,
                  all_particles, ace, ar, shs, out_max):
    """Sum the per-thread buffers into ``ace`` (+ gravity for fluid; y = 0 in 2D), ``ar`` (+ density diffusion
    unless switched off near boundaries) and the shifting sums ``shs`` (∇C, w; zeroed when the shifting mode
    ignores boundaries and the particle has one). ``out_max[k] = (max |a| without gravity over fluid,
    max |v| over fluid or all particles)`` for chunk k."""
    nthreads = bace.shape[0]
    nchunk = out_max.shape[0]
    ddt_cut = ddt_mode == 1 or ddt_mode == 2
    shift_cut = shift_mode == 1 or shift_mode == 2
    for k in prange(nchunk):
        lo = (m * k) // nchunk
        hi = (m * (k + 1)) // nchunk
        amax = 0.0
        vmax = 0.0
        for i in range(lo, hi):
            if img[i] != 0:
                continue
            sx = 0.0
            sy = 0.0
            sz = 0.0
            sr = 0.0
            sd = 0.0
            fl = 0
            for t in range(nthreads):
                sx += bace[t, i, 0]
                sy += bace[t, i, 1]
                sz += bace[t, i, 2]
                sr += bar[t, i]
                sd += bdd[t, i]
                fl |= bflag[t, i]
            if not (ddt_cut and fl != 0):
                sr += sd
            ar[i] = sr
            fluid = ph[i] != nph
            if dim == 2:
                sy = 0.0
            if fluid:
                a2 = sx * sx + sy * sy + sz * sz
                if a2 > amax:
                    amax = a2
                ace[i, 0] = sx + gravity[0]
                ace[i, 1] = 0.0 if dim == 2 else sy + gravity[1]
                ace[i, 2] = sz + gravity[2]
            else:
                ace[i, 0] = 0.0
                ace[i, 1] = 0.0
                ace[i, 2] = 0.0
            if fluid or all_particles:
                v2 = np.float64(vel[i, 0]) ** 2 + np.float64(vel[i, 1]) ** 2 + np.float64(vel[i, 2]) ** 2
                if v2 > vmax:
                    vmax = v2
            if shift_mode > 0:
                if fluid and not (shift_cut and fl != 0):
                    for a in range(4):
                        acc = 0.0
                        for t in range(nthreads):
                            acc += bsh[t, i, a]
                        shs[i, a] = acc
                else:
                    for a in range(4):
                        shs[i, a] = 0.0
        out_max[k, 0] = math.sqrt(amax)
        out_max[k, 1] = math.sqrt(vmax)


@njit(cache=True, parallel=True)
def rheology_pass(KERNEL, pos, vel, rho, ph, img, idp, m, cbeg, n, reach, kc, nph, pmass, tab, gnorm, src,
                  gamma_dot, eta, sten, st):
    """Apparent viscosity of every particle from the SPH velocity gradient (DualSPHysics VelocityGradientType 2).

    For each real fluid particle: (∇v)_ab = gnorm Σ_j (m_j/ρ_j) (v_j - v_i)_a (∇_iW_ij)_b over the full stencil
    (boundary neighbours at their own, wall, velocity), gnorm = 1/c with c the lattice factor of
    :func:`nnsph.kernels.laplacian_lattice_factor` (on the lattice Σ_j V_j (x_j - x_i)⊗∇_iW_ij = cI, 0.9922 at
    h = √2·dp: normalised, the gradient is exact for a linear field on the initial lattice, as the pressure
    gradient; docs/rheology.md), γ̇_i = sqrt(2 D:D) (:func:`nnsph.rheology.shear_rate_of`) and
    η_i = :func:`nnsph.rheology.law_eta` (γ̇_i; the law column ``tab[T_LAW:, ph_i]`` of its phase and its
    per-particle state row ``st[i]``), kinematic [m²/s]. Periodic images copy γ̇ and η of their real particle (``src``: scratch of
    length max idp + 1). Boundary particles get η = 0 (the viscous terms use η_j = η_i at walls). ``sten`` (m × 6:
    xx, yy, zz, xy, xz, yz) receives the specific viscous stress S_i = τ_i/ρ_i = 2 η_i D_i [m²/s²] (0 for boundary
    particles), a diagnostic: the force pass uses the pair stress, not S_i."""
    ncx, ncy, ncz = n[0], n[1], n[2]
    h = kc[0]
    r2max = 4.0 * h * h
    nxy = ncx * ncy
    for i in prange(m):
        gamma_dot[i] = 0.0
        eta[i] = 0.0
        for a in range(6):
            sten[i, a] = 0.0
        if img[i] != 0 or ph[i] == nph:
            continue
        lo = 0
        hi = ncx * ncy * ncz
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if cbeg[mid] <= i:
                lo = mid
            else:
                hi = mid
        c = lo
        iz = c // nxy
        iy = (c - iz * nxy) // ncx
        ix = c - iz * nxy - iy * ncx
        xlo = ix - reach if ix >= reach else 0
        xhi = ix + reach if ix + reach < ncx else ncx - 1
        # ∇v in scalars (g_ab = ∂v_a/∂x_b): no array allocated per particle inside the step loop
        g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        vxi = np.float64(vel[i, 0])
        vyi = np.float64(vel[i, 1])
        vzi = np.float64(vel[i, 2])
        for zz in range(max(iz - reach, 0), min(iz + reach + 1, ncz)):
            for yy in range(max(iy - reach, 0), min(iy + reach + 1, ncy)):
                b = (zz * ncy + yy) * ncx
                for j in range(cbeg[b + xlo], cbeg[b + xhi + 1]):
                    dx = xi - pos[j, 0]
                    dy = yi - pos[j, 1]
                    dz = zi - pos[j, 2]
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 >= r2max or r2 < 1e-18:
                        continue
                    vf = pmass[ph[j]] / rho[j] * kernel_f(KERNEL, math.sqrt(r2), kc)
                    dvx = np.float64(vel[j, 0]) - vxi
                    dvy = np.float64(vel[j, 1]) - vyi
                    dvz = np.float64(vel[j, 2]) - vzi
                    g00 += vf * dvx * dx
                    g01 += vf * dvx * dy
                    g02 += vf * dvx * dz
                    g10 += vf * dvy * dx
                    g11 += vf * dvy * dy
                    g12 += vf * dvy * dz
                    g20 += vf * dvz * dx
                    g21 += vf * dvz * dy
                    g22 += vf * dvz * dz
        # the lattice normalisation (docstring)
        g00 *= gnorm
        g01 *= gnorm
        g02 *= gnorm
        g10 *= gnorm
        g11 *= gnorm
        g12 *= gnorm
        g20 *= gnorm
        g21 *= gnorm
        g22 *= gnorm
        gd = shear_rate_of(g00, g01, g02, g10, g11, g12, g20, g21, g22)
        k = ph[i]
        gamma_dot[i] = gd
        e = rheology.law_eta(tab, T_LAW, k, gd, st, i)
        eta[i] = e
        sten[i, 0] = 2.0 * e * g00
        sten[i, 1] = 2.0 * e * g11
        sten[i, 2] = 2.0 * e * g22
        sten[i, 3] = e * (g01 + g10)
        sten[i, 4] = e * (g02 + g20)
        sten[i, 5] = e * (g12 + g21)
    # images: the values of their real particle
    for i in range(m):
        if img[i] == 0:
            src[idp[i]] = i
    for i in prange(m):
        if img[i] != 0:
            s = src[idp[i]]
            gamma_dot[i] = gamma_dot[s]
            eta[i] = eta[s]
            for a in range(6):
                sten[i, a] = sten[s, a]
