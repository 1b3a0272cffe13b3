"""Compare a run with an analytic solution: ``compare(rundir, kind, overrides)`` → ``compare/errors.json`` + CSVs.

Kinds (formulas in :mod:`postprocess.analytic`, ``reference/validation.md`` §1; metrics §2; thresholds §3):

=======================  ==================================================================================
``newtonian-poiseuille``  Morris et al. (1997) start-up series at the snapshot's time (``mode=steady``: the
                          parabola); body force g along the flow, ν = the phase's ``visco``
``couette``               Morris start-up series for a Newtonian phase, the linear steady profile for any
                          other law (or ``mode=steady``); wall velocities from the boundary particles
``poiseuille``            steady plane Poiseuille of the phase's law by stress inversion (HBP, bi-viscosity,
                          cap: the law the solver solves) and the ideal Bingham / HB / power law
``incline``               free-surface uniform flow: bed = the wall below, surface = the top of the fluid
``layers``                N stacked phases of any laws between the walls (dynamic units ρ_k·visco, ρ_k·τ_y,
                          body force ρ_k·g), moving top wall allowed
=======================  ==================================================================================

**Geometry** (from the run's first snapshot, whose particles sit on the gencase lattice): the profile axis
``axis`` (default z) is the wall-normal coordinate, ``component`` (default x) the flow direction. A no-slip wall
is placed AT the innermost boundary-particle row on each side of the fluid (the first boundary row beyond the
outermost fluid row) — where the solver's DBC no-slip wall measurably sits (docs/solver.md "Where the no-slip wall
sits"; DualSPHysics' CasePoiseuille compares with walls at its first boundary rows z = 0 and 1). The authored
channel cases put that row exactly on the analytic wall, fluid rows at dp, 2dp, … (docs/cases.md). A free surface
is half a dp above the top fluid row. Every position can be overridden (``wall_low``, ``wall_high``, ``surface``,
``interfaces``). Layer interfaces lie midway between the adjacent rows of two phases.

**Metrics**: particles are binned dp wide between the walls, the bins centred on the lattice rows (from half a dp
below the lowest fluid row of the first snapshot, i.e. half a dp inside a wall that carries a boundary row, and
never beyond a wall; up to a free surface); in each bin the SPH mean is
compared with the mean of the reference evaluated at the same particles (so particles placed on the exact profile
give zero error for any binning). ``rel_l2`` = ‖ū_SPH − ū_ref‖₂/‖ū_ref‖₂ over the non-empty bins; ``linf`` (m/s)
and ``linf_rel`` (÷ max|ū_ref|); flow rate per unit width, SPH = Σ ū_bin·width plus each half-dp strip between a
wall and the first bin, integrated on the straight line from the wall's reference velocity to the first bin mean;
reference = exact integral between the walls; ``poiseuille`` and
``incline``: the plug half-width (thickness) fitted by least squares to u = C[(a−y0)^p − (max(d, y0) − y0)^p],
p = 1 + 1/n, C and y0 free (d = distance from the zero-stress plane, a = its distance to the wall), and its
error against the ideal τ_y/G in dp; the mean apparent viscosity over the inner half of the plug (when the
snapshots hold ``eta``; kinematic, as the snapshots, and ×ρ in Pa·s); the plug velocity (the mean over the
particles of the ideal plug, distance < y0, against the exact profile's mean at the same particles:
:func:`_plug_velocity`); ``layers``: the velocity at each interface (SPH and reference bins both interpolated
linearly to it) and the shear stress on each side of it (:func:`interface_stress_metrics`). ``secondary``
repeats the profile metrics against the other references (the ideal law, the steady state of a start-up).

**Start-up history** (``poiseuille`` when the case's law, body force and gap are those of the Lapillonne et al.
(2025) data, :func:`startup_reference`, or ``uc_history=COLUMN``): u_c(t) of every part of the run
(:func:`centre_velocity_history`: the fluid particles within 0.75 dp of the centre line) against the reference
history: ``uc_history_max_rel_error`` over t ∈ [0.01, 1] s and the early core acceleration
(:func:`startup_metrics`); these, the plug velocity and the plug viscosity are then also ``checks``
(validation.md §3, Lapillonne A, B: 2 %, 25 %, 3 %, 10 %).

**Files** (in ``outdir``, default ``DIROUT/compare``):

- ``errors.json``: ``kind, run, part, time, t, axis, component, dp, reference``, ``pass`` (all checks),
  ``checks`` = {metric: {value, threshold, pass}} against the "good" thresholds of validation.md §3,
  ``metrics``, ``secondary``, ``parameters`` (everything the reference used), ``notes``, ``files``; with
  :func:`run_compare` over several parts also ``series``.
- ``profile_<kind>.csv``: ``<axis>, u_sph, u_sph_std, u_ref, u_ref_centre, [u_<secondary>_ref], count`` per bin.
- ``analytic_<kind>.csv``: ``<axis>, u_ref, [u_<secondary>_ref]`` on 401 points between the walls.
- ``eta_<kind>.csv`` (snapshots with ``eta``): ``<axis>, eta_sph, eta_sph_std, eta_ref, count`` (kinematic).
- ``history_<kind>.csv`` (with a start-up reference): ``t, uc_sph, uc_ref, rel_error, count`` per part, and
  ``history_ref_<kind>.csv``: ``t, uc_ref``, the reference data up to the last part.

**Overrides** (``overrides`` dict, values as numbers or text): see :data:`OVERRIDES`.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
from scipy import optimize

from nnsph import rheology
from nnsph.errors import NnsphError, closest
from nnsph.fileio import write_text_atomic
from nnsph.rundir import RunDir
from nnsph.snapshot import TYPE_FLUID, Snapshot

from . import analytic as A
from .profile import axis_index, bin_edges, bin_width, binned_stats, columns_csv_text

KINDS = ("newtonian-poiseuille", "couette", "poiseuille", "incline", "layers")

#: override key -> (type, description)
OVERRIDES = {
    "axis": (str, "wall-normal profile axis x|y|z (default z)"),
    "component": (str, "flow velocity component x|y|z (default x)"),
    "wall_low": (float, "position of the lower no-slip wall [m] (default: inferred from the particles)"),
    "wall_high": (float, "position of the upper no-slip wall [m]"),
    "surface": (float, "incline: free-surface position [m] (default: top fluid row + dp/2)"),
    "interfaces": (list, "layers: interface positions [m], comma separated"),
    "g": (float, "body force per unit mass along the flow [m/s^2] (default: the case gravity component)"),
    "phase": (int, "phase index for single-law kinds when the fluid has several phases"),
    "visco": (float, "kinematic viscosity / consistency K/rho [m^2/s]"),
    "tau_yield": (float, "specific yield stress tau_y/rho [m^2/s^2]"),
    "hbp_m": (float, "Papanastasiou exponent m [s] (inf: ideal law)"),
    "hbp_n": (float, "flow index n"),
    "tau_max": (float, "bi-viscosity yield stress, specific [m^2/s^2]"),
    "bi_multi": (float, "bi-viscosity multiplier"),
    "eta_cap": (float, "viscosity cap, kinematic [m^2/s] (default: ViscoCap, or K + m tau_y)"),
    "U": (float, "velocity of the upper wall along the flow [m/s] (default: from the boundary particles)"),
    "u_bottom": (float, "velocity of the lower wall along the flow [m/s]"),
    "mode": (str, "newtonian-poiseuille, couette: startup (default) | steady"),
    "t0": (float, "start time of the flow [s] for start-up series (default 0)"),
    "bins": (str, "bin width: a length [m] or a multiple of dp ('dp', '2dp'; default dp)"),
    "uc_history": (str, "poiseuille: start-up reference, a column of lapillonne_poiseuille_centreline_history.csv "
                        "(default: the column of the case's law, if the data has one; 'none': no history)"),
    "stress_fit": (int, "layers: velocity bins fitted on each side of an interface for its shear stress, the "
                        "nearest N (default 0: every bin of the layer)"),
    "accel_tmax": (float, "poiseuille: early core acceleration fitted over the parts with 0 < t <= accel_tmax [s] "
                          "(default 0.005)"),
}

#: "good" thresholds of validation.md §3 used in ``checks``
THRESHOLDS = {
    "transient_rel_l2": 0.03, "steady_rel_l2": 0.02, "flow_rate_rel": 0.02, "plug_half_width_dp": 1.0,
    "interface_velocity_rel": 0.03, "stress_jump_rel": 0.10,
    # Lapillonne A, B (applied when the case matches the start-up reference data, :func:`startup_reference`)
    "plug_velocity_rel": 0.02, "plug_eta_rel": 0.25, "uc_history_rel": 0.03, "core_acceleration_rel": 0.10,
}

#: the start-up reference of the Lapillonne et al. (2025) Poiseuille benchmark (validation.md §1(c))
STARTUP_HISTORY_FILE = "lapillonne_poiseuille_centreline_history.csv"
#: validation.md §3: max relative error of u_c(t) over t in this window [s]
STARTUP_WINDOW = (0.01, 1.0)
#: default end of the early-acceleration fit [s] (the parts with 0 < t <= it)
ACCEL_TMAX = 0.005
#: the steady window of :func:`plug_eta_window`: the parts with t >= this fraction of the last part's time
PLUG_ETA_WINDOW = 0.5


# =================================================================================================================
# inputs
# =================================================================================================================

def parse_overrides(overrides: dict | None) -> dict:
    """Typed overrides; :class:`NnsphError` for an unknown key ("did you mean") or a bad value."""
    out = {}
    for key, raw in (overrides or {}).items():
        if key not in OVERRIDES:
            raise NnsphError(f"unknown compare parameter '{key}'{closest(key, OVERRIDES)}; known: "
                             f"{', '.join(OVERRIDES)}")
        typ = OVERRIDES[key][0]
        try:
            if typ is float:
                out[key] = float(raw)
            elif typ is int:
                out[key] = int(raw)
            elif typ is list:
                items = raw if isinstance(raw, (list, tuple)) else str(raw).replace(";", ",").split(",")
                out[key] = [float(v) for v in items if str(v).strip() != ""]
            else:
                out[key] = str(raw)
        except (TypeError, ValueError):
            raise NnsphError(f"compare parameter {key}={raw!r} is not a {typ.__name__}") from None
    if "mode" in out and out["mode"] not in ("startup", "steady"):
        raise NnsphError(f"compare parameter mode='{out['mode']}' must be startup or steady")
    return out


def load_reference_csv(path) -> tuple[list[str], dict[str, np.ndarray]]:
    """A validation CSV (``#`` comment lines, a header, numbers): (comment lines, {column: array})."""
    path = Path(path)
    if not path.is_file():
        raise NnsphError(f"{path}: no such reference file")
    lines = path.read_text(encoding="utf-8").splitlines()
    comments = [ln[1:].strip() for ln in lines if ln.startswith("#")]
    k = next((i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")), None)
    if k is None:
        raise NnsphError(f"{path}: no header line")
    names = [c.strip() for c in lines[k].split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=k + 1, ndmin=2)
    return comments, {n: data[:, i] for i, n in enumerate(names)}


class _Geometry:
    """Walls, free surface and phase rows along the profile axis, from a snapshot on the lattice."""

    def __init__(self, snap: Snapshot, ai: int, dp: float):
        s = snap["pos"][:, ai]
        fluid = snap["type"] == TYPE_FLUID
        if not fluid.any():
            raise NnsphError("no fluid particles in the snapshot")
        self.dp = dp
        self.fluid_lo, self.fluid_hi = float(s[fluid].min()), float(s[fluid].max())
        sb = s[~fluid]
        below = sb[sb < self.fluid_lo - 0.25 * dp]
        above = sb[sb > self.fluid_hi + 0.25 * dp]
        # the no-slip walls: the innermost boundary row on each side (module docstring)
        self.wall_low = float(below.max()) if below.size else None
        self.wall_high = float(above.min()) if above.size else None
        self.surface = self.fluid_hi + 0.5 * dp
        ph = snap["phase"][fluid]
        self.phase_rows = {int(p): (float(s[fluid][ph == p].min()), float(s[fluid][ph == p].max()))
                           for p in np.unique(ph)}


# =================================================================================================================
# the comparison
# =================================================================================================================

def compare(rundir, kind: str, overrides: dict | None = None, part: int = -1, outdir=None,
            history: bool = True) -> dict:
    """Compare snapshot ``part`` of a run with the analytic solution ``kind`` (module docstring).

    Writes the files of the module docstring to ``outdir`` (default ``DIROUT/compare``) and returns the
    ``errors.json`` content (a dict). ``part`` indexes the run's parts (negative from the end). ``history``:
    also the start-up metrics over every part of the run (``poiseuille`` with a start-up reference).
    Raises :class:`NnsphError` (one line) for an unknown kind or parameter, or missing geometry/parameters.
    """
    if kind not in KINDS:
        raise NnsphError(f"unknown analytic solution '{kind}'{closest(kind, KINDS)} (one of {', '.join(KINDS)})")
    ov = parse_overrides(overrides)
    rd = rundir if isinstance(rundir, RunDir) else RunDir(rundir)
    case = rd.case
    snap = rd.read(part)
    first = rd.read(0)
    dp = float(case.constants.dp)
    ai = axis_index(ov.get("axis", "z"))
    ci = axis_index(ov.get("component", "x"), "component")
    if ai == ci:
        raise NnsphError("the profile axis and the flow component must differ")
    geo = _Geometry(first, ai, dp)
    g = ov.get("g", float(case.constants.gravity[ci]))
    t = snap.time - ov.get("t0", 0.0)

    fluid = snap["type"] == TYPE_FLUID
    s = snap["pos"][fluid, ai]
    u = snap["vel"][fluid, ci]
    eta = snap["eta"][fluid] if "eta" in snap else None
    phase_idx = snap["phase"][fluid]

    ctx = _Context(kind=kind, case=case, ov=ov, geo=geo, dp=dp, g=g, t=t, s=s, u=u, eta=eta,
                   phase_idx=phase_idx, snap=snap, ai=ai, ci=ci)
    ref = {"newtonian-poiseuille": _ref_newtonian_poiseuille, "couette": _ref_couette,
           "poiseuille": _ref_poiseuille, "incline": _ref_incline, "layers": _ref_layers}[kind](ctx)

    # -- binning and metrics (on the particles the reference selected) ---------------------------------------
    s, u, eta = ctx.s, ctx.u, ctx.eta
    lo, hi = ref["range"]
    # bins centred on the lattice rows: from half a dp below the lowest fluid row (at a wall; never beyond it)
    walls = ref.get("walls", ("low", "high"))        # the ends of the range that are no-slip walls
    blo = min(max(lo, geo.fluid_lo - 0.5 * dp), hi) if "low" in walls else lo
    bhi = max(min(hi, geo.fluid_hi + 0.5 * dp), blo) if "high" in walls else hi
    edges = bin_edges(blo, bhi, bin_width(ov.get("bins", "dp"), dp))
    count, mean, std = binned_stats(s, u, edges)
    _, ref_mean, _ = binned_stats(s, ref["u"](s), edges)
    ok = count > 0
    centres = 0.5 * (edges[:-1] + edges[1:])
    widths = np.diff(edges)
    metrics = _profile_metrics(mean[ok], ref_mean[ok])
    metrics["flow_rate_ref"] = ref["flow_rate"]
    metrics["flow_rate_sph"] = float(np.sum(mean[ok] * widths[ok]) + _wall_strips(ref["u"], lo, hi, blo, bhi,
                                                                                centres, mean, ok))
    metrics["flow_rate_rel_error"] = _rel(metrics["flow_rate_sph"], ref["flow_rate"])
    metrics["bins"] = int(ok.sum())
    metrics["particles"] = int(count.sum())
    axis_name = "xyz"[ai]
    vel_cols = {axis_name: centres, "u_sph": mean, "u_sph_std": std, "u_ref": ref_mean,
                "u_ref_centre": ref["u"](centres)}
    secondary = {}
    for name, fn in ref.get("secondary", {}).items():
        _, sm, _ = binned_stats(s, fn(s), edges)
        secondary[name] = _profile_metrics(mean[ok], sm[ok])
        vel_cols[f"u_{name}_ref"] = sm
    vel_cols["count"] = count
    if "plug" in ref:
        metrics.update(_plug_metrics(ref["plug"], centres[ok], mean[ok], dp))
        metrics.update(_plug_velocity(ref, s, u, ref["u"]))
        if eta is not None and ref.get("eta") is not None:
            metrics.update(_plug_eta(ref, s, eta))
            if history:
                metrics.update(plug_eta_window(rd, ai, ref, ref["parameters"].get("phase")))
    hist_cols = None
    startup = ref.get("startup")
    if startup is not None and history:
        ht, huc, hcount = centre_velocity_history(rd, ai, ci, ref["parameters"]["centre"], dp, ov.get("t0", 0.0),
                                                  ref["parameters"].get("phase"))
        sm, href, snotes = startup_metrics(ht, huc, startup["t"], startup["uc"], startup["accel_theory"],
                                           accel_tmax=ov.get("accel_tmax", ACCEL_TMAX))
        metrics.update(uc_history_column=startup["column"], **sm)
        ref.setdefault("notes", []).extend(snotes)
        with np.errstate(divide="ignore", invalid="ignore"):
            hrel = np.where(href != 0.0, (huc - href) / np.abs(href), np.nan)
        hist_cols = {"t": ht, "uc_sph": huc, "uc_ref": href, "rel_error": hrel, "count": hcount}
        last = ht[-1] if ht.size else 0.0
        keep = startup["t"] <= last
        keep[np.searchsorted(startup["t"], last):][:1] = True      # and the first reference point beyond
        hist_ref_cols = {"t": startup["t"][keep], "uc_ref": startup["uc"][keep]}
    eta_cols = None
    if eta is not None and ref.get("eta") is not None:
        _, em, es = binned_stats(s, eta, edges)
        _, erm, _ = binned_stats(s, ref["eta"](s), edges)
        eta_cols = {axis_name: centres, "eta_sph": em, "eta_sph_std": es, "eta_ref": erm, "count": count}
    if "interfaces" in ref:
        for i, item in enumerate(_interface_metrics(ref, centres[ok], mean[ok], ref_mean[ok])):
            metrics[f"interface_{i}"] = item
        if "stress" in ref and "laws" in ref:
            for i, item in enumerate(interface_stress_metrics(ref, centres[ok], mean[ok], ref_mean[ok], dp,
                                                              ov.get("stress_fit", STRESS_FIT_BINS))):
                metrics[f"interface_{i}"].update(item)

    checks = _checks(kind, ref, metrics)
    _interface_stress_checks(metrics, checks)
    result = {
        "kind": kind, "run": str(rd.path), "part": rd.parts[part].name, "time": snap.time, "t": t,
        "axis": axis_name, "component": "xyz"[ci], "dp": dp, "reference": ref["name"],
        "pass": all(c["pass"] for c in checks.values()),
        "checks": checks, "metrics": metrics, "secondary": secondary, "parameters": ref["parameters"],
        "notes": "; ".join(ref.get("notes", [])),
    }

    # -- files ---------------------------------------------------------------------------------------------------
    out = Path(outdir) if outdir is not None else rd.path / "compare"
    files = {"errors": out / "errors.json", "profile": out / f"profile_{kind}.csv",
             "analytic": out / f"analytic_{kind}.csv"}
    if eta_cols is not None:
        files["eta"] = out / f"eta_{kind}.csv"
    if hist_cols is not None:
        files["history"] = out / f"history_{kind}.csv"
        files["history_ref"] = out / f"history_ref_{kind}.csv"
    head = [f"nnsph compare {kind}: {rd.path} {rd.parts[part].name}, t = {t!r} s; reference: {ref['name']}",
            f"{axis_name}: bin centre [m] (bins {bin_width(ov.get('bins', 'dp'), dp)!r} m wide from {blo!r}); "
            f"u_sph, u_sph_std: SPH mean and std [m/s]; u_ref: the reference averaged over the same particles; "
            f"u_ref_centre: at the bin centre; count: particles"]
    write_text_atomic(files["profile"], columns_csv_text(vel_cols, head))
    x = np.linspace(lo, hi, 401)
    dense = {axis_name: x, "u_ref": ref["u"](x), **{f"u_{k}_ref": fn(x) for k, fn in ref.get("secondary", {}).items()}}
    write_text_atomic(files["analytic"], columns_csv_text(dense, [f"nnsph compare {kind}: {ref['name']}",
                                                                  f"{axis_name} [m]; velocities [m/s]"]))
    if eta_cols is not None:
        write_text_atomic(files["eta"], columns_csv_text(eta_cols, [
            f"nnsph compare {kind}: apparent kinematic viscosity [m^2/s] per bin, SPH and reference"]))
    if hist_cols is not None:
        write_text_atomic(files["history"], columns_csv_text(hist_cols, [
            f"nnsph compare {kind}: centre-line velocity u_c(t) per part (mean flow velocity of the fluid particles "
            f"within 0.75 dp of the centre line) against {startup['column']} of {STARTUP_HISTORY_FILE}",
            "t [s]; uc_sph, uc_ref [m/s] (uc_ref: PCHIP of the reference at t); rel_error = (uc_sph - uc_ref)/|uc_ref|; "
            "count: particles"]))
        write_text_atomic(files["history_ref"], columns_csv_text(hist_ref_cols, [
            f"nnsph compare {kind}: reference centre-line velocity {startup['column']} of {STARTUP_HISTORY_FILE}",
            "t [s]; uc_ref [m/s]"]))
    result["files"] = {k: str(v) for k, v in files.items()}
    result = _jsonable(result)
    write_text_atomic(files["errors"], json.dumps(result, indent=2) + "\n")
    return result


def run_compare(rundir, kind: str, overrides: dict | None = None, parts: str | None = None,
                outdir=None) -> list[Path]:
    """CLI entry point: :func:`compare` for the parts ``"A:B"`` (inclusive part numbers; default: the last part).

    With one part the files of :func:`compare` go to ``outdir`` (default ``DIROUT/compare``). With several, each
    earlier part goes to ``outdir/parts/Part_NNNN/``, the last to ``outdir`` itself, and its ``errors.json`` gains
    ``series``: part, time and the main metrics of every part (start-up histories). Returns the files written.
    """
    from .vtk import parse_parts

    rd = rundir if isinstance(rundir, RunDir) else RunDir(rundir)
    out = Path(outdir) if outdir is not None else rd.path / "compare"
    indices = parse_parts(parts, rd.part_numbers()) if parts else [len(rd.parts) - 1]
    results = [compare(rd, kind, overrides, part=i, outdir=out / "parts" / rd.parts[i].stem, history=False)
               for i in indices[:-1]]
    last = compare(rd, kind, overrides, part=indices[-1], outdir=out)
    written = [Path(f) for r in results for f in r["files"].values()]
    if results:
        last["series"] = [{"part": r["part"], "time": r["time"], "t": r["t"], "pass": r["pass"],
                           **{k: r["metrics"][k] for k in ("rel_l2", "linf_rel", "flow_rate_rel_error")}}
                          for r in (*results, last)]
        write_text_atomic(last["files"]["errors"], json.dumps(last, indent=2) + "\n")
    return written + [Path(f) for f in last["files"].values()]


class _Context:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b != 0 else (0.0 if a == 0 else math.inf)


def _profile_metrics(u_sph, u_ref) -> dict:
    diff = u_sph - u_ref
    nref = float(np.sqrt(np.sum(u_ref ** 2)))
    linf = float(np.max(np.abs(diff))) if diff.size else math.nan
    umax = float(np.max(np.abs(u_ref))) if u_ref.size else math.nan
    return {"rel_l2": float(np.sqrt(np.sum(diff ** 2))) / nref if nref > 0 else math.nan,
            "linf": linf, "linf_rel": linf / umax if umax > 0 else math.nan}


def _need(ov: dict, geo_value, key: str, kind: str):
    v = ov.get(key, geo_value)
    if v is None:
        raise NnsphError(f"compare {kind}: cannot infer {key} (no boundary particles beyond the fluid on that side); "
                         f"give {key}=POSITION")
    return float(v)


def _walls(ctx) -> tuple[float, float]:
    lo = _need(ctx.ov, ctx.geo.wall_low, "wall_low", ctx.kind)
    hi = _need(ctx.ov, ctx.geo.wall_high, "wall_high", ctx.kind)
    if not hi > lo:
        raise NnsphError(f"compare {ctx.kind}: wall_high={hi} must be above wall_low={lo}")
    return lo, hi


def _single_phase(ctx) -> int | None:
    """The phase index of a single-law comparison (None for a case without phases)."""
    present = sorted(set(int(p) for p in np.unique(ctx.phase_idx)))
    if "phase" in ctx.ov:
        p = ctx.ov["phase"]
        if ctx.case.phases and not 0 <= p < len(ctx.case.phases):
            raise NnsphError(f"compare {ctx.kind}: phase={p} is not a phase index (0..{len(ctx.case.phases) - 1})")
        keep = ctx.phase_idx == p
        ctx.s, ctx.u = ctx.s[keep], ctx.u[keep]
        ctx.eta = ctx.eta[keep] if ctx.eta is not None else None
        return p if ctx.case.phases else None
    if len(present) > 1:
        raise NnsphError(f"compare {ctx.kind}: the fluid has {len(present)} phases {present}; use --analytic "
                         f"layers, or choose one with phase=INDEX")
    return present[0] if ctx.case.phases else None


def _law_params(ctx) -> dict:
    """Kinematic/specific law parameters of the selected phase, with overrides (and validation)."""
    p = _single_phase(ctx)
    case, ov = ctx.case, ctx.ov
    if p is not None:
        ph = case.phases[p]
        par = dict(visco=ph.visco, tau_yield=ph.tau_yield, hbp_m=ph.hbp_m, hbp_n=ph.hbp_n, tau_max=ph.tau_max,
                   bi_multi=ph.bi_multi, rho=ph.rhop, phase=p, mkfluid=ph.mkfluid)
    else:
        nu = case.param("Visco") if case.param("ViscoTreatment") == 2 else None
        if "visco" not in ov and nu is None:
            raise NnsphError(f"compare {ctx.kind}: the case has no phases and no laminar viscosity "
                             f"(ViscoTreatment=2 + Visco); give visco=NU")
        par = dict(visco=nu, tau_yield=0.0, hbp_m=0.0, hbp_n=1.0, tau_max=0.0, bi_multi=0.0,
                   rho=case.constants.rhop0, phase=None, mkfluid=None)
    for key in ("visco", "tau_yield", "hbp_m", "hbp_n", "tau_max", "bi_multi"):
        if key in ov:
            par[key] = ov[key]
    if p is not None and rheology.phase_law(ph).kind is not rheology.HBP:
        raise NnsphError(f"compare {ctx.kind}: phase {p} has the law '{rheology.phase_law(ph).kind.name}', which "
                         "has no analytic reference (only the HBP / bi-viscosity family)")
    cap = ov.get("eta_cap", case.param("ViscoCap") or 0.0)
    # the HBP kind completes (default cap) and checks the parameters, with the overrides applied
    law = rheology.PhaseLaw("hbp", dict(visco=par["visco"], tau_yield=par["tau_yield"], HBP_m=par["hbp_m"],
                                        HBP_n=par["hbp_n"], tau_max=par["tau_max"], Bi_multi=par["bi_multi"],
                                        eta_cap=cap), where=f"compare {ctx.kind}")
    par["eta_cap"] = law["eta_cap"]
    par["eta_cap_default"] = not cap
    return par


def _law(par: dict, ideal: bool = False) -> A.Law:
    """The analytic law of kinematic/specific parameters ``par`` (``ideal``: unregularised, same yield stress)."""
    K, n = par["visco"], par["hbp_n"]
    if ideal:
        ty = par["tau_max"] if par["tau_max"] > 0 else (par["tau_yield"] if par["hbp_m"] > 0 else 0.0)
        return A.Law(K=K, tau_y=ty, n=n)
    return A.Law(K=K, tau_y=par["tau_yield"], m=par["hbp_m"], n=n, tau_max=par["tau_max"],
                 bi_multi=par["bi_multi"], eta_cap=par["eta_cap"])


def _is_newtonian(par: dict) -> bool:
    return par["hbp_n"] == 1.0 and par["tau_max"] == 0.0 and (par["tau_yield"] == 0.0 or par["hbp_m"] == 0.0)


def _need_g(ctx):
    if ctx.g == 0.0:
        raise NnsphError(f"compare {ctx.kind}: no body force along {'xyz'[ctx.ci]} (gravity component is 0); "
                         f"give g=ACCEL")
    return ctx.g


# -- kinds -------------------------------------------------------------------------------------------------------

def _ref_newtonian_poiseuille(ctx) -> dict:
    lo, hi = _walls(ctx)
    par = _law_params(ctx)
    g = _need_g(ctx)
    L, nu = hi - lo, par["visco"]
    mode = ctx.ov.get("mode", "startup")
    notes = [] if _is_newtonian(par) else [f"phase is not Newtonian; its visco={nu} is used as nu"]

    def steady(x):
        return A.morris_poiseuille_steady(np.asarray(x) - lo, L, g, nu)

    if mode == "steady":
        fn, name, transient = steady, "poiseuille steady (parabola)", False
    else:
        def fn(x):
            return A.morris_poiseuille(np.asarray(x) - lo, ctx.t, L, g, nu)
        name = f"Morris (1997) Poiseuille start-up at t={ctx.t:.6g} s"
        transient = _transient(fn, steady, lo, hi)
    return {"name": name, "u": fn, "range": (lo, hi), "transient": transient,
            "flow_rate": A.profile_flow_rate(fn, lo, hi),
            "secondary": {"steady": steady} if mode != "steady" else {},
            "parameters": {"wall_low": lo, "wall_high": hi, "L": L, "g": g, "nu": nu, "mode": mode, **_pp(par)},
            "notes": notes, "eta": lambda x: np.full(np.shape(x), nu)}


def _transient(fn, steady, lo, hi) -> bool:
    """Whether the start-up profile still differs from steady by more than 1e-3 (relative L2)."""
    x = np.linspace(lo, hi, 101)
    a, b = fn(x), steady(x)
    return bool(np.linalg.norm(a - b) > 1e-3 * np.linalg.norm(b))


def _wall_strips(fref, lo, hi, blo, bhi, centres, mean, ok) -> float:
    """Flow rate of the strips [lo, blo] and [bhi, hi] between a wall and the first/last bin: the velocity taken
    linear from the wall's reference velocity to the nearest non-empty bin mean (trapezoidal rule)."""
    q = 0.0
    idx = np.nonzero(ok)[0]
    if not idx.size:
        return q
    for wall, b, i in ((lo, blo, idx[0]), (hi, bhi, idx[-1])):
        width = abs(b - wall)
        if width > 0.0:
            uw = float(fref(np.array([wall]))[0])
            q += width * (uw + (mean[i] - uw) * width / (2.0 * abs(centres[i] - wall)))
    return q


def _wall_velocity(ctx, side: str, wall: float) -> float:
    """Mean flow velocity of the boundary particles at and beyond ``wall`` on ``side``."""
    snap = ctx.snap
    s = snap["pos"][:, ctx.ai]
    bd = snap["type"] != TYPE_FLUID
    tol = 0.25 * ctx.dp
    sel = bd & ((s > wall - tol) if side == "high" else (s < wall + tol))
    return float(np.mean(snap["vel"][sel, ctx.ci])) if sel.any() else 0.0


def _ref_couette(ctx) -> dict:
    lo, hi = _walls(ctx)
    par = _law_params(ctx)
    if ctx.g != 0.0 and "g" not in ctx.ov:
        raise NnsphError(f"compare couette: the case has a body force g={ctx.g} along the flow; use layers "
                         f"(steady, with body force) or give g=0")
    U = ctx.ov.get("U", _wall_velocity(ctx, "high", hi))
    ub = ctx.ov.get("u_bottom", _wall_velocity(ctx, "low", lo))
    if U == 0.0 and ub == 0.0:
        raise NnsphError("compare couette: both walls are at rest; give U=VELOCITY of the upper wall")
    L, nu = hi - lo, par["visco"]
    mode = ctx.ov.get("mode", "startup")
    notes = []
    if mode == "startup" and not _is_newtonian(par):
        mode = "steady"
        notes.append("non-Newtonian phase: no start-up series; compared with the steady linear profile")

    def steady(x):
        return A.couette_steady(np.asarray(x) - lo, L, U, ub)

    if mode == "steady":
        fn, name, transient = steady, "Couette steady (linear, any law)", False
    else:
        def fn(x):
            return A.morris_couette(np.asarray(x) - lo, ctx.t, L, U, nu, ub)
        name = f"Morris (1997) Couette start-up at t={ctx.t:.6g} s"
        transient = _transient(fn, steady, lo, hi)
    law = _law(par)
    gd = abs(U - ub) / L
    return {"name": name, "u": fn, "range": (lo, hi), "transient": transient,
            "flow_rate": A.profile_flow_rate(fn, lo, hi),
            "secondary": {"steady": steady} if mode != "steady" else {},
            "parameters": {"wall_low": lo, "wall_high": hi, "L": L, "U": U, "u_bottom": ub, "mode": mode, **_pp(par)},
            "notes": notes, "eta": (lambda x: np.full(np.shape(x), float(law.eta(gd)))) if mode == "steady" else None}


def _pp(par: dict) -> dict:
    """Law parameters for errors.json (kinematic/specific, as in the case)."""
    keys = ("phase", "mkfluid", "rho", "visco", "tau_yield", "hbp_m", "hbp_n", "tau_max", "bi_multi", "eta_cap",
            "eta_cap_default")
    return {k: par[k] for k in keys if k in par}


def _ref_poiseuille(ctx) -> dict:
    lo, hi = _walls(ctx)
    par = _law_params(ctx)
    g = _need_g(ctx)
    c, a = 0.5 * (lo + hi), 0.5 * (hi - lo)
    law, ideal = _law(par), _law(par, ideal=True)

    def fn(x):
        return A.poiseuille_steady(np.asarray(x) - c, a, g, law)

    def fi(x):
        return A.poiseuille_steady(np.asarray(x) - c, a, g, ideal)

    def eta_ref(x):
        return law.eta(law.shear_rate(abs(g) * np.abs(np.asarray(x) - c)))

    y0 = ideal.tau_y / abs(g)
    notes = [] if y0 < a else [f"no flow: plug half-width {y0} >= a = {a}"]
    startup, why = startup_reference(par, g, a, ctx.ov.get("uc_history"))
    if startup is None and "uc_history" in ctx.ov:
        notes.append(why)
    return {"name": "steady Poiseuille, exact profile of the phase law by stress inversion", "u": fn,
            "range": (lo, hi), "transient": False, "flow_rate": A.poiseuille_flow_rate(a, g, law),
            "secondary": {"ideal": fi},
            "plug": {"distance": lambda x: np.abs(np.asarray(x) - c), "a": a, "n": par["hbp_n"], "y0": y0,
                     "sign": math.copysign(1.0, g), "centre": c},
            "eta": eta_ref, "eta_plug_region": lambda x: np.abs(np.asarray(x) - c) < 0.5 * y0,
            "startup": startup,
            "parameters": {"wall_low": lo, "wall_high": hi, "centre": c, "a": a, "g": g,
                           "plug_half_width_ideal": y0, **_pp(par),
                           **({"uc_history": startup["column"], "uc_history_file": startup["file"]}
                              if startup else {})},
            "notes": notes}


def _ref_incline(ctx) -> dict:
    bed = _need(ctx.ov, ctx.geo.wall_low, "wall_low", ctx.kind)
    surface = float(ctx.ov.get("surface", ctx.geo.surface))
    if not surface > bed:
        raise NnsphError(f"compare incline: surface={surface} must be above the bed wall_low={bed}")
    par = _law_params(ctx)
    g = _need_g(ctx)
    h = surface - bed
    law, ideal = _law(par), _law(par, ideal=True)

    def fn(x):
        return A.incline_steady(np.asarray(x) - bed, h, g, law)

    def fi(x):
        return A.incline_steady(np.asarray(x) - bed, h, g, ideal)

    def eta_ref(x):
        return law.eta(law.shear_rate(abs(g) * np.clip(surface - np.asarray(x), 0.0, None)))

    hp = ideal.tau_y / abs(g)
    return {"name": "uniform free-surface flow on an incline, exact profile of the phase law", "u": fn,
            "range": (bed, surface), "walls": ("low",), "transient": False,
            "flow_rate": A.incline_flow_rate(h, g, law),
            "secondary": {"ideal": fi},
            "plug": {"distance": lambda x: np.clip(surface - np.asarray(x), 0.0, None), "a": h, "n": par["hbp_n"],
                     "y0": hp, "sign": math.copysign(1.0, g), "centre": surface},
            "eta": eta_ref, "eta_plug_region": lambda x: (surface - np.asarray(x)) < 0.5 * hp,
            "parameters": {"wall_low": bed, "surface": surface, "h": h, "g": g, "plug_thickness_ideal": hp,
                           "mean_velocity_ideal": A.incline_mean_velocity_ideal(h, g, ideal.K, ideal.tau_y,
                                                                                ideal.n), **_pp(par)},
            "notes": []}


def _ref_layers(ctx) -> dict:
    lo, hi = _walls(ctx)
    case, ov = ctx.case, ctx.ov
    if not case.phases:
        raise NnsphError("compare layers: the case has no <nnphases>")
    rows = ctx.geo.phase_rows
    order = sorted(rows, key=lambda p: rows[p][0])
    if "interfaces" in ov:
        inter = list(ov["interfaces"])
        if len(inter) != len(order) - 1:
            raise NnsphError(f"compare layers: {len(order)} phases need {len(order) - 1} interfaces "
                             f"(got {len(inter)})")
    else:
        inter = [0.5 * (rows[a][1] + rows[b][0]) for a, b in zip(order[:-1], order[1:])]
    edges = [lo, *inter, hi]
    if np.any(np.diff(edges) <= 0):
        raise NnsphError(f"compare layers: walls and interfaces are not in order: {edges}")
    g = ctx.g
    cap_param = ov.get("eta_cap", case.param("ViscoCap") or 0.0)
    laws, ideal_laws, forces, layers = [], [], [], []
    for p in order:
        ph = case.phases[p]
        laws.append(A.Law.from_phase(ph, rho=ph.rhop, eta_cap=cap_param or None))
        ideal_laws.append(A.Law.from_phase(ph, rho=ph.rhop, ideal=True))
        forces.append(ph.rhop * g)
        layers.append({"phase": p, "mkfluid": ph.mkfluid, "rho": ph.rhop, "visco": ph.visco,
                       "tau_yield": ph.tau_yield, "hbp_m": ph.hbp_m, "hbp_n": ph.hbp_n, "tau_max": ph.tau_max,
                       "bi_multi": ph.bi_multi, "eta_cap": laws[-1].eta_cap / ph.rhop})
    U = ov.get("U", _wall_velocity(ctx, "high", hi))
    ub = ov.get("u_bottom", _wall_velocity(ctx, "low", lo))
    if g == 0.0 and U == 0.0 and ub == 0.0:
        raise NnsphError("compare layers: no body force along the flow and both walls at rest; give g= or U=")
    ch = A.LayeredChannel(edges, laws, forces, ub, U)
    secondary = {}
    if any(lw.yield_stress > 0 for lw in laws):
        secondary["ideal"] = A.LayeredChannel(edges, ideal_laws, forces, ub, U).velocity
    rho = np.array([case.phases[p].rhop for p in order])

    def eta_ref(x):
        x = np.asarray(x, dtype=float)
        tau, idx = ch.stress(x), ch.layer_index(x)
        out = np.empty(x.shape)
        for i, lw in enumerate(laws):
            sel = idx == i
            out[sel] = lw.eta(lw.shear_rate(tau[sel])) / rho[i]
        return out

    return {"name": f"steady layered channel, {len(order)} layers, exact profile by stress inversion",
            "u": ch.velocity, "range": (lo, hi), "transient": False, "flow_rate": ch.flow_rate(),
            "secondary": secondary, "eta": eta_ref,
            "interfaces": [(y, float(ch.velocity(np.array([y]))[0])) for y in inter],
            "stress": ch.stress, "laws": laws,        # for interface_stress_metrics
            "parameters": {"wall_low": lo, "wall_high": hi, "interfaces": inter, "g": g, "U": U, "u_bottom": ub,
                           "layers": layers},
            "notes": []}


# -- derived metrics ---------------------------------------------------------------------------------------------

def fit_plug(distance, u, a: float, n: float, y0_guess: float) -> tuple[float, float]:
    """Least-squares fit of u = C[(a−y0)^p − (max(d, y0) − y0)^p], p = 1 + 1/n (validation.md §2): (C, y0)."""
    d = np.asarray(distance, dtype=float)
    u = np.asarray(u, dtype=float)
    p = 1.0 + 1.0 / n

    def shape(y0):
        return (a - y0) ** p - (np.maximum(d, y0) - y0) ** p

    def resid(x):
        return x[0] * shape(x[1]) - u

    y0s = float(np.clip(y0_guess, 0.0, 0.9 * a))
    sh = shape(y0s)
    C0 = float(np.dot(sh, u) / np.dot(sh, sh)) if np.dot(sh, sh) > 0 else 1.0
    best = None
    for start in {y0s, 0.25 * a, 0.0}:
        r = optimize.least_squares(resid, [C0, start], bounds=([-np.inf, 0.0], [np.inf, a * (1 - 1e-9)]),
                                   x_scale=[abs(C0) or 1.0, a], xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if best is None or r.cost < best.cost:
            best = r
    return float(best.x[0]), float(best.x[1])


def _plug_metrics(plug: dict, centres, mean, dp: float) -> dict:
    d = plug["distance"](centres)
    C, y0 = fit_plug(d, mean * plug["sign"], plug["a"], plug["n"], plug["y0"])
    return {"plug_half_width_fit": y0, "plug_half_width_ref": plug["y0"],
            "plug_half_width_error_dp": (y0 - plug["y0"]) / dp, "plug_fit_C": C * plug["sign"]}


def _plug_eta(ref: dict, s, eta) -> dict:
    sel = ref["eta_plug_region"](s)
    if not sel.any():
        return {}
    sph, want = float(np.mean(eta[sel])), float(np.mean(ref["eta"](s[sel])))
    out = {"plug_eta_mean_sph": sph, "plug_eta_mean_ref": want, "plug_eta_rel_error": _rel(sph, want),
           "plug_eta_particles": int(sel.sum())}
    rho = ref["parameters"].get("rho")
    if rho:      # kinematic (the snapshots' eta) x rho: the dynamic values validation.md quotes [Pa s]
        out.update(plug_eta_mean_sph_Pa_s=rho * sph, plug_eta_mean_ref_Pa_s=rho * want)
    return out


def plug_eta_window(rd: RunDir, ai: int, ref: dict, phase: int | None = None, frac: float = PLUG_ETA_WINDOW) -> dict:
    """The plug-η metric of :func:`_plug_eta` over the steady window: every part with t ≥ ``frac``·t_last (the
    last part included). The mean η over the plug region is a noisy reading (the law amplifies the plug's small
    shear-rate noise by m; docs/rheology.md, "Pair viscosity"), so next to the last part's value this gives
    ``plug_eta_window_mean_rel_error`` (the mean over the window's parts of their signed relative errors
    η_sph/η_ref − 1; the last-part key ``plug_eta_rel_error`` is unsigned), ``plug_eta_window_worst_rel_error``
    (the one of largest magnitude, signed) and its time, the number of parts and the window's first time.
    Information only: no threshold reads it. Empty when no part has η."""
    t_last = rd.read(len(rd.parts) - 1, fields=[]).time
    errs, times = [], []
    for i in range(len(rd.parts)):
        snap = rd.read(i, fields=[])
        if snap.time < frac * t_last - 1e-12:
            continue
        snap = rd.read(i)
        if "eta" not in snap:
            continue
        sel = snap["type"] == TYPE_FLUID
        if phase is not None:
            sel &= snap["phase"] == phase
        e = _plug_eta(ref, snap["pos"][sel, ai], snap["eta"][sel])
        if e and e["plug_eta_mean_ref"] != 0:
            errs.append(e["plug_eta_mean_sph"] / e["plug_eta_mean_ref"] - 1.0)
            times.append(snap.time)
    if not errs:
        return {}
    k = int(np.argmax(np.abs(errs)))
    return {"plug_eta_window_mean_rel_error": float(np.mean(errs)), "plug_eta_window_worst_rel_error": errs[k],
            "plug_eta_window_worst_t": times[k], "plug_eta_window_parts": len(errs),
            "plug_eta_window_t_first": times[0]}


def _interface_metrics(ref: dict, centres, mean, ref_mean) -> list[dict]:
    """Velocity at each interface: the SPH and reference bin means, both linearly interpolated to the interface
    (the same operation on both, so exact data give 0), error relative to the exact interface velocity."""
    out = []
    for y, u_exact in ref["interfaces"]:
        u_sph, u_ref = float(np.interp(y, centres, mean)), float(np.interp(y, centres, ref_mean))
        out.append({"position": y, "u_exact": u_exact, "u_ref_bins": u_ref, "u_sph": u_sph,
                    "rel_error": abs(u_sph - u_ref) / abs(u_exact) if u_exact else math.inf})
    return out


# -- shear stress on both sides of each layer interface (validation.md §3, two-layer Newtonian) ------------------

#: default number of velocity bins fitted on each side of an interface (:func:`interface_stress_metrics`; 0: all
#: the bins of the layer)
STRESS_FIT_BINS = 0


def _one_sided_slope(c, u, y: float, deg: int = 2) -> float:
    """du/dy at ``y`` of the least-squares polynomial (degree ``deg``, less with few points) through (c, u)."""
    deg = min(deg, len(c) - 1)
    if deg < 1:
        return math.nan
    coef = np.polynomial.polynomial.polyfit(np.asarray(c) - y, np.asarray(u), deg)
    return float(coef[1])


def interface_stress_metrics(ref: dict, centres, mean, ref_mean, dp: float, nfit: int = STRESS_FIT_BINS
                             ) -> list[dict]:
    """Shear stress on each side of every layer interface from the binned SPH profile (validation.md §1(e), §3:
    "stress jump / τ_interface").

    On each side of the interface y_i the bins of that layer (centres strictly inside it; with ``nfit`` > 0 only
    the ``nfit`` nearest to y_i) are fitted by least squares with a parabola (the exact Newtonian profile of a
    body-force-driven layer; a line with 2 bins); its slope at y_i gives γ̇± and τ± = T±(γ̇±), the law of that
    side in dynamic units [Pa] (μ± du/dy for Newtonian layers): the stress the bulk of each layer carries to the
    interface. The default fits the whole layer because the bins within the kernel support of the interface hold
    the SPH smoothing of the velocity kink: a stencil of the nearest few bins measures that smoothing, and the
    result then depends on the stencil (CaseTwoLayerPoiseuilleCoarse: 64 % with 2 bins, 15 % with 4, 3.5 % with
    the 10 of the layer). The exact solution has a continuous stress τ_i = ``ref["stress"](y_i)``:

    - ``stress_jump_rel`` = |τ⁺ − τ⁻| / |τ_i| (the §3 metric);
    - ``stress_low_rel_error``, ``stress_high_rel_error`` = (τ± − τ_i)/|τ_i|, signed; ``stress_rel_error`` = the
      larger in magnitude (each side's error, which a symmetric smearing of the kink leaves in the jump unseen);
    - ``stress_jump_rel_ref_bins``: the same fits on the reference's bin means (the fit's own error: 0 to
      round-off for Newtonian layers with the particles on the lattice rows, the profiles being parabolas).

    ``ref`` needs ``interfaces`` [(y, u)], ``parameters.{wall_low, wall_high}``, ``laws`` (one :class:`Law` per
    layer, bottom up, dynamic units) and ``stress`` (the exact τ(y)); the bins are ``centres`` with the SPH and
    reference means."""
    centres, mean, ref_mean = (np.asarray(a, dtype=float) for a in (centres, mean, ref_mean))
    ys = [y for y, _ in ref["interfaces"]]
    edges = [ref["parameters"]["wall_low"], *ys, ref["parameters"]["wall_high"]]
    laws = ref["laws"]
    out = []
    for i, y in enumerate(ys):
        tau = float(ref["stress"](np.array([y]))[0])
        sides = {}
        for side, (a, b), law in (("low", (edges[i], y), laws[i]), ("high", (y, edges[i + 2]), laws[i + 1])):
            inside = np.nonzero((centres > a) & (centres < b))[0]
            inside = inside[np.argsort(np.abs(centres[inside] - y), kind="stable")]
            if nfit > 0:
                inside = inside[:nfit]
            c = centres[inside]
            rate = _one_sided_slope(c, mean[inside], y)
            rate_ref = _one_sided_slope(c, ref_mean[inside], y)
            sides[side] = (float(law.stress(np.array([rate]))[0]) if math.isfinite(rate) else math.nan,
                           float(law.stress(np.array([rate_ref]))[0]) if math.isfinite(rate_ref) else math.nan,
                           rate, len(c))
        (lo, lo_ref, g_lo, n_lo), (hi, hi_ref, g_hi, n_hi) = sides["low"], sides["high"]
        scale = abs(tau) if tau != 0.0 else math.nan
        e_lo, e_hi = (lo - tau) / scale, (hi - tau) / scale
        out.append({"stress_exact": tau, "stress_low": lo, "stress_high": hi,
                    "shear_rate_low": g_lo, "shear_rate_high": g_hi, "stress_fit_bins": [n_lo, n_hi],
                    "stress_jump_rel": abs(hi - lo) / scale,
                    "stress_low_rel_error": e_lo, "stress_high_rel_error": e_hi,
                    "stress_rel_error": e_lo if abs(e_lo) >= abs(e_hi) else e_hi,
                    "stress_jump_rel_ref_bins": abs(hi_ref - lo_ref) / scale})
    return out


def _interface_stress_checks(m: dict, checks: dict) -> None:
    """Adds ``interface_<i>_stress_jump_rel`` to ``checks`` ("good" of validation.md §3: 10 %)."""
    for key in sorted(k for k in m if k.startswith("interface_") and isinstance(m[k], dict)):
        v = m[key].get("stress_jump_rel")
        if v is not None:
            checks[f"{key}_stress_jump_rel"] = {"value": v, "threshold": THRESHOLDS["stress_jump_rel"],
                                                "pass": bool(math.isfinite(v) and abs(v) <= THRESHOLDS[
                                                    "stress_jump_rel"])}


def _checks(kind: str, ref: dict, m: dict) -> dict:
    """``{metric: {"value", "threshold", "pass"}}`` against the "good" thresholds of validation.md §3."""
    T = THRESHOLDS
    checks = {}

    def add(metric, value, thr):
        checks[metric] = {"value": value, "threshold": thr,
                          "pass": bool(value is not None and math.isfinite(value) and abs(value) <= thr)}

    add("rel_l2", m["rel_l2"], T["transient_rel_l2"] if ref["transient"] else T["steady_rel_l2"])
    if kind in ("poiseuille", "incline"):
        add("flow_rate_rel_error", m["flow_rate_rel_error"], T["flow_rate_rel"])
        if "plug_half_width_error_dp" in m and m["plug_half_width_ref"] > 0:
            add("plug_half_width_error_dp", m["plug_half_width_error_dp"], T["plug_half_width_dp"])
    if ref.get("startup") is not None:
        # the case is the benchmark of the start-up data (Lapillonne A/B): its rows of validation.md §3
        for metric, thr in (("plug_velocity_rel_error", T["plug_velocity_rel"]),
                            ("plug_eta_rel_error", T["plug_eta_rel"]),
                            ("uc_history_max_rel_error", T["uc_history_rel"]),
                            ("core_acceleration_rel_error", T["core_acceleration_rel"])):
            if metric in m:
                add(metric, m[metric], thr)
    for key in sorted(k for k in m if k.startswith("interface_")):
        add(f"{key}_velocity_rel_error", m[key]["rel_error"], T["interface_velocity_rel"])
    return checks


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else ("inf" if f > 0 else "-inf") if math.isinf(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# =================================================================================================================
# plug velocity and start-up history (Lapillonne et al. 2025 Poiseuille A/B; validation.md §1(c), §3)
# =================================================================================================================

#: columns of the start-up data: u_c of the HBP law with exponent m, of the Newtonian fluid of consistency K,
#: optionally in DualSPHysics' convention (suffix _dsph50: taken by name only)
_HISTORY_COLUMN = re.compile(r"^uc_(?:(?:hbp|bingham)_m(?P<m>[0-9.eE+]+)|(?P<newt>newtonian)_K)(?P<dsph>_dsph50)?$")
_HISTORY_PARAM = re.compile(r"(?<![\w/])(rho|g|K|tau_y|a)=([-+0-9.eE]+)")
#: relative tolerance when matching the case's law and geometry to the data's
_MATCH_RTOL = 1e-6
#: the windows of the start-up metrics are widened by this fraction (part times overshoot TimeOut by < dt)
_WINDOW_SLACK = 1e-3


def _close(x: float, y: float, rtol: float = _MATCH_RTOL) -> bool:
    return math.isfinite(x) and math.isfinite(y) and abs(x - y) <= rtol * max(abs(x), abs(y))


def startup_reference(par: dict, g: float, a: float, column: str | None = None, path=None) -> tuple[dict | None, str]:
    """The centre-velocity start-up history u_c(t) of a plane Poiseuille case, from the reference data
    ``tests/data/reference/lapillonne_poiseuille_centreline_history.csv`` (validation.md §1(c); Lapillonne et al.
    2025, GMD 18:7059): u_c(t) from rest of one geometry and fluid (first comment line: ρ, g, K [Pa s], τ_y [Pa],
    half-gap a [m]) for several laws, by the method of lines (400 cells across the gap; u_c = the mean of the two
    central cells). Columns: ``uc_hbp_m<M>`` (HBP, n = 1, m = M s), ``uc_bingham_m1e4`` (HBP, m = 1e4 s),
    ``uc_newtonian_K`` (Newtonian, μ = K); ``*_dsph50``: the same in DualSPHysics' convention.

    ``column`` None: the column of the case's law — kinematic/specific ``par`` (:func:`_law_params`) with
    visco = K/ρ, tau_yield = τ_y/ρ (or a Newtonian phase), hbp_m = M, n = 1, no active viscosity cap, body force
    |g| and half-gap ``a`` equal to the data's within 1e-6 (relative); the ``_dsph50`` columns (another law) are
    taken by name only. ``column`` "none": no history. Returns ({"column", "file", "t" [s], "uc" [m/s, signed
    by g], "accel_theory"}, "") or (None, the reason there is none). The initial core acceleration of a yield-stress
    fluid, once the plug has formed, is g − τ_y/(ρa) (the plug's momentum balance with the yield stress at the
    walls; validation.md §1(c)); g for a Newtonian one.
    """
    from .validate import REFERENCE

    path = Path(path) if path is not None else REFERENCE / STARTUP_HISTORY_FILE
    if column is not None and column.strip().lower() == "none":
        return None, "start-up history disabled (uc_history=none)"
    comments, cols = load_reference_csv(path)
    names = [c for c in cols if _HISTORY_COLUMN.match(c)]
    sign = math.copysign(1.0, g)
    yield_law = par["tau_yield"] > 0.0 and par["hbp_m"] > 0.0
    theory = abs(g) - (par["tau_yield"] / a if yield_law else 0.0)

    def found(name, why=""):
        return {"column": name, "file": str(path), "t": cols["t"], "uc": sign * cols[name],
                "accel_theory": sign * theory}, why

    if column is not None:
        if column not in names:
            raise NnsphError(f"compare poiseuille: uc_history={column!r} is not a column of {path.name}"
                             f"{closest(column, names)}; known: {', '.join(names)}, none")
        return found(column)
    data = dict((k, float(v)) for k, v in _HISTORY_PARAM.findall(comments[0] if comments else ""))
    if not {"rho", "g", "K", "tau_y", "a"} <= set(data):
        raise NnsphError(f"{path}: the first comment line does not give rho, g, K, tau_y and a")
    rho = data["rho"]
    if not (_close(abs(g), data["g"]) and _close(a, data["a"]) and _close(par["visco"], data["K"] / rho)
            and par["hbp_n"] == 1.0 and par["tau_max"] == 0.0):
        return None, (f"no start-up reference: {path.name} is for g = {data['g']:g} m/s^2, a = {data['a']:g} m, "
                      f"K/rho = {data['K'] / rho:g} m^2/s, n = 1 (this case: g = {abs(g):g}, a = {a:g}, "
                      f"visco = {par['visco']:g}, n = {par['hbp_n']:g})")
    for name in names:
        mt = _HISTORY_COLUMN.match(name)
        if mt["dsph"]:
            continue
        if mt["newt"] and not yield_law:
            return found(name)
        if mt["m"] and yield_law and _close(par["tau_yield"], data["tau_y"] / rho) \
                and _close(par["hbp_m"], float(mt["m"])) \
                and par["eta_cap"] >= (par["visco"] + par["hbp_m"] * par["tau_yield"]) * (1.0 - 1e-9):
            return found(name)
    return None, (f"no start-up reference: {path.name} has no column for tau_yield = {par['tau_yield']:g} m^2/s^2, "
                  f"hbp_m = {par['hbp_m']:g} s (with an inactive viscosity cap); columns: {', '.join(names)}")


def centre_velocity_history(rd: RunDir, ai: int, ci: int, centre: float, dp: float, t0: float = 0.0,
                            phase: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u_c(t) of every part: the mean flow velocity (component ``ci``) of the fluid particles on the centre
    row(s), |s − centre| < 0.75 dp along the profile axis ``ai`` — the lattice row on the centre line when there
    is one (2a/dp even, the authored cases), else the two rows at ±dp/2: the particle analogue of the
    reference's "mean of the two central cells". ``phase``: that phase only. Returns (t − t0 [s], u_c [m/s],
    particles per part); a part without such particles is left out."""
    ts, ucs, counts = [], [], []
    for i in range(len(rd.parts)):
        snap = rd.read(i, fields=[])
        sel = (snap["type"] == TYPE_FLUID) & (np.abs(snap["pos"][:, ai] - centre) < 0.75 * dp)
        if phase is not None:
            sel &= snap["phase"] == phase
        if sel.any():
            ts.append(snap.time - t0)
            ucs.append(float(np.mean(snap["vel"][sel, ci])))
            counts.append(int(sel.sum()))
    return np.array(ts), np.array(ucs), np.array(counts, dtype=int)


def startup_metrics(t, uc, ref_t, ref_uc, accel_theory: float, window=STARTUP_WINDOW,
                    accel_tmax: float = ACCEL_TMAX) -> tuple[dict, np.ndarray, list[str]]:
    """Start-up metrics of a centre-velocity history (validation.md §3, Lapillonne A/B), ``t`` [s], ``uc`` [m/s]:

    - ``uc_history_max_rel_error`` = max |u_c − u_c,ref|/|u_c,ref| over the parts with t in ``window`` (widened by
      1e-3 of its ends: part times overshoot TimeOut by less than a step), u_c,ref = the reference history
      interpolated (monotone cubic, PCHIP; < 1e-5 relative on this data) at the part's own time; with its time
      ``uc_history_max_rel_error_t``, the number of parts and their times ``uc_history_t_first/last``;
    - ``core_acceleration_sph``: the least-squares slope of u_c over the parts with 0 < t ≤ ``accel_tmax`` (at
      least 2; t = 0 excluded), ``core_acceleration_ref``: the same fit of the reference history at the same times,
      ``core_acceleration_rel_error`` = |sph − ref|/|ref|; ``core_acceleration_theory`` = g − τ_y/(ρa) and
      ``core_acceleration_theory_rel_error`` against it (the reference's own slope over 1 … 5 ms is 0.751 m/s²,
      6 % below 0.8: the wall stress grows as the plug accelerates). Absent (with a note) when the run has fewer
      than 2 such parts — never extrapolated.

    Returns (metrics, u_c,ref at ``t`` (NaN outside the data), notes).
    """
    from scipy.interpolate import PchipInterpolator

    t, uc = np.asarray(t, dtype=float), np.asarray(uc, dtype=float)
    ref_t, ref_uc = np.asarray(ref_t, dtype=float), np.asarray(ref_uc, dtype=float)
    inside = (t >= ref_t[0]) & (t <= ref_t[-1])
    ref_at = np.full(t.shape, math.nan)
    ref_at[inside] = PchipInterpolator(ref_t, ref_uc)(t[inside])
    m, notes = {}, []
    lo, hi = window
    w = inside & (t >= lo * (1.0 - _WINDOW_SLACK)) & (t <= hi * (1.0 + _WINDOW_SLACK)) & (ref_at != 0.0)
    m["uc_history_window"] = [lo, hi]
    m["uc_history_parts"] = int(w.sum())
    if w.any():
        rel = np.abs(uc[w] - ref_at[w]) / np.abs(ref_at[w])
        k = int(np.argmax(rel))
        m.update(uc_history_max_rel_error=float(rel[k]), uc_history_max_rel_error_t=float(t[w][k]),
                 uc_history_mean_rel_error=float(np.mean(rel)),
                 uc_history_t_first=float(t[w][0]), uc_history_t_last=float(t[w][-1]))
        if t[w][0] > lo * (1.0 + _WINDOW_SLACK):
            notes.append(f"start-up history: the first part in [{lo:g}, {hi:g}] s is at t = {t[w][0]:.6g} s "
                         f"(rerun with --tout 0.001 --tmax 0.05 for the start of the window)")
    else:
        notes.append(f"start-up history: no part with {lo:g} <= t <= {hi:g} s")
    e = inside & (t > 0.0) & (t <= accel_tmax * (1.0 + _WINDOW_SLACK))
    m["core_acceleration_tmax"] = accel_tmax
    m["core_acceleration_parts"] = int(e.sum())
    m["core_acceleration_theory"] = accel_theory
    if e.sum() >= 2:
        a_sph = float(np.polyfit(t[e], uc[e], 1)[0])
        a_ref = float(np.polyfit(t[e], ref_at[e], 1)[0])
        m.update(core_acceleration_sph=a_sph, core_acceleration_ref=a_ref,
                 core_acceleration_rel_error=_rel(a_sph, a_ref),
                 core_acceleration_theory_rel_error=_rel(a_sph, accel_theory))
    else:
        notes.append(f"early core acceleration not available: {int(e.sum())} part(s) with 0 < t <= {accel_tmax:g} s "
                     f"(needs 2; rerun with --tout 0.001 --tmax 0.05)")
    return m, ref_at, notes


def _plug_velocity(ref: dict, s, u, fref) -> dict:
    """Plug velocity: the mean flow velocity of the fluid particles in the ideal plug (distance < y0 from the
    zero-stress plane) against the mean of the exact profile at the same particles (0 for particles on the exact
    profile, whichever rows the plug edge takes in); ``plug_velocity_centre_exact``: the exact velocity on the
    zero-stress plane (HBP: the Bingham plug velocity + τ_y/(ρgm); it differs from the plug mean by < 2e-4 for
    Lapillonne A/B)."""
    plug = ref["plug"]
    if not 0.0 < plug["y0"] < plug["a"]:
        return {}
    sel = plug["distance"](s) < plug["y0"]
    if not sel.any():
        return {}
    sph, want = float(np.mean(u[sel])), float(np.mean(fref(s[sel])))
    return {"plug_velocity_sph": sph, "plug_velocity_ref": want, "plug_velocity_rel_error": _rel(sph, want),
            "plug_velocity_centre_exact": float(fref(np.array([plug["centre"]]))[0]),
            "plug_velocity_particles": int(sel.sum())}
