"""``incline``: uniform steady free-surface flow of the phase's law down an incline (the body force g along the
flow): τ(z) = G·(h − z) from the free surface, the exact profile by stress inversion of the law
(:func:`postprocess.analytic.incline_steady`), ``secondary`` the ideal law; the bed is the wall below, the surface
half a dp above the top fluid row. Metrics: the profile metrics, the flow rate (a check) and the plug (the
unyielded layer at the surface, :mod:`.plug`)."""

from __future__ import annotations

import math

import numpy as np

from nnsph.errors import NnsphError

from .. import analytic as A
from .base import ProfileBenchmark, ProfileReference, RunView, law, law_parameters, law_params, need, need_g
from .plug import Plug, PlugGroup


def reference(view: RunView) -> ProfileReference:
    bed = need(view.ov, view.geo.wall_low, "wall_low", view.kind)
    surface = float(view.ov.get("surface", view.geo.surface))
    if not surface > bed:
        raise NnsphError(f"compare incline: surface={surface} must be above the bed wall_low={bed}")
    par = law_params(view)
    g = need_g(view)
    h = surface - bed
    lw, ideal = law(par), law(par, ideal=True)

    def fn(x):
        return A.incline_steady(np.asarray(x) - bed, h, g, lw)

    def fi(x):
        return A.incline_steady(np.asarray(x) - bed, h, g, ideal)

    def eta_ref(x):
        return lw.eta(lw.shear_rate(abs(g) * np.clip(surface - np.asarray(x), 0.0, None)))

    hp = ideal.tau_y / abs(g)
    plug = Plug(distance=lambda x: np.clip(surface - np.asarray(x), 0.0, None), a=h, n=par["hbp_n"], y0=hp,
                sign=math.copysign(1.0, g), centre=surface, eta_region=lambda x: (surface - np.asarray(x)) < 0.5 * hp)
    return ProfileReference(
        name="uniform free-surface flow on an incline, exact profile of the phase law", u=fn, range=(bed, surface),
        walls=("low",), transient=False, flow_rate=A.incline_flow_rate(h, g, lw), secondary={"ideal": fi},
        eta=eta_ref, check_flow_rate=True, groups=[PlugGroup(plug)],
        parameters={"wall_low": bed, "surface": surface, "h": h, "g": g, "plug_thickness_ideal": hp,
                    "mean_velocity_ideal": A.incline_mean_velocity_ideal(h, g, ideal.K, ideal.tau_y, ideal.n),
                    **law_parameters(par)})


BENCHMARK = ProfileBenchmark(
    kind="incline", title="uniform free-surface flow down an incline of the phase law",
    needs=("a wall below (the bed) and a free surface", "a body force along the flow", "one phase"),
    reference=reference)
