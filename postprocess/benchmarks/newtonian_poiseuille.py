"""``newtonian-poiseuille``: the start-up of plane Poiseuille flow of a Newtonian fluid from rest, Morris, Fox &
Zhu (1997, J. Comput. Phys. 136:214) (series in :func:`postprocess.analytic.morris_poiseuille`), at the
snapshot's time; ``mode=steady``: the steady parabola u = g/(2ν)·y(L − y). Body force g along the flow, ν = the
phase's ``visco`` (kinematic [m²/s])."""

from __future__ import annotations

import numpy as np

from .. import analytic as A
from .base import (ProfileBenchmark, ProfileReference, RunView, is_newtonian, law_parameters, law_params, need_g,
                   transient, walls)


def reference(view: RunView) -> ProfileReference:
    lo, hi = walls(view)
    par = law_params(view)
    g = need_g(view)
    L, nu = hi - lo, par["visco"]
    mode = view.ov.get("mode", "startup")
    notes = [] if is_newtonian(par) else [f"phase is not Newtonian; its visco={nu} is used as nu"]

    def steady(x):
        return A.morris_poiseuille_steady(np.asarray(x) - lo, L, g, nu)

    if mode == "steady":
        fn, name, moving = steady, "poiseuille steady (parabola)", False
    else:
        def fn(x):
            return A.morris_poiseuille(np.asarray(x) - lo, view.t, L, g, nu)
        name = f"Morris (1997) Poiseuille start-up at t={view.t:.6g} s"
        moving = transient(fn, steady, lo, hi)
    return ProfileReference(
        name=name, u=fn, range=(lo, hi), transient=moving, flow_rate=A.profile_flow_rate(fn, lo, hi),
        secondary={"steady": steady} if mode != "steady" else {},
        parameters={"wall_low": lo, "wall_high": hi, "L": L, "g": g, "nu": nu, "mode": mode, **law_parameters(par)},
        notes=notes, eta=lambda x: np.full(np.shape(x), nu))


BENCHMARK = ProfileBenchmark(
    kind="newtonian-poiseuille", title="Morris et al. (1997) Poiseuille start-up (mode=steady: the parabola)",
    needs=("two no-slip walls", "a body force along the flow", "one phase (its visco is nu)"), reference=reference)
