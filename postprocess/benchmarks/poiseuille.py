"""``poiseuille``: steady plane Poiseuille flow of the phase's law between two no-slip walls, driven by a body
force g along the flow. The exact profile by stress inversion: τ(y) = G·y (G = ρg, y from the centre plane), the
shear rate γ̇ = T⁻¹(|τ|) of the law the solver solves (HBP / bi-viscosity / cap, :class:`postprocess.analytic.Law`),
u(y) = ∫_y^a γ̇ dy' (:func:`postprocess.analytic.poiseuille_steady`); ``secondary``: the ideal Bingham / HB / power
law of the same yield stress (Bird, Dai & Yarusso 1983). Metrics: the profile metrics, the flow rate (a check), the
plug (:mod:`.plug`) and, when the case is the Lapillonne et al. (2025) benchmark, its start-up history
(:mod:`.lapillonne`)."""

from __future__ import annotations

import math

import numpy as np

from .. import analytic as A
from .base import ProfileBenchmark, ProfileReference, RunView, law, law_parameters, law_params, need_g, walls
from .lapillonne import StartupGroup, startup_reference
from .plug import Plug, PlugGroup


def reference(view: RunView) -> ProfileReference:
    lo, hi = walls(view)
    par = law_params(view)
    g = need_g(view)
    c, a = 0.5 * (lo + hi), 0.5 * (hi - lo)
    lw, ideal = law(par), law(par, ideal=True)

    def fn(x):
        return A.poiseuille_steady(np.asarray(x) - c, a, g, lw)

    def fi(x):
        return A.poiseuille_steady(np.asarray(x) - c, a, g, ideal)

    def eta_ref(x):
        return lw.eta(lw.shear_rate(abs(g) * np.abs(np.asarray(x) - c)))

    y0 = ideal.tau_y / abs(g)
    notes = [] if y0 < a else [f"no flow: plug half-width {y0} >= a = {a}"]
    startup, why = startup_reference(par, g, a, view.ov.get("uc_history"))
    if startup is None and "uc_history" in view.ov:
        notes.append(why)
    plug = Plug(distance=lambda x: np.abs(np.asarray(x) - c), a=a, n=par["hbp_n"], y0=y0,
                sign=math.copysign(1.0, g), centre=c, eta_region=lambda x: np.abs(np.asarray(x) - c) < 0.5 * y0)
    groups = [PlugGroup(plug)]
    if startup is not None:
        groups.append(StartupGroup(startup, c, par.get("phase")))
    return ProfileReference(
        name="steady Poiseuille, exact profile of the phase law by stress inversion", u=fn, range=(lo, hi),
        transient=False, flow_rate=A.poiseuille_flow_rate(a, g, lw), secondary={"ideal": fi}, eta=eta_ref,
        check_flow_rate=True, groups=groups, notes=notes,
        parameters={"wall_low": lo, "wall_high": hi, "centre": c, "a": a, "g": g, "plug_half_width_ideal": y0,
                    **law_parameters(par),
                    **({"uc_history": startup["column"], "uc_history_file": startup["file"]} if startup else {})})


BENCHMARK = ProfileBenchmark(
    kind="poiseuille", title="steady plane Poiseuille of the phase law (stress inversion), plug, start-up history",
    needs=("two no-slip walls", "a body force along the flow", "one phase"), reference=reference)
