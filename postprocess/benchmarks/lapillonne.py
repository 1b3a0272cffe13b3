"""The Lapillonne et al. (2025, Geosci. Model Dev. 18:7059) plane-Poiseuille benchmark of a regularised Bingham
(HBP) fluid: its start-up reference data and metrics, a :class:`StartupGroup` of the ``poiseuille`` reference.

When the case's law, body force and gap are those of the data (:func:`startup_reference`, or ``uc_history=COLUMN``),
``nnpost compare --analytic poiseuille`` adds the centre-line velocity history u_c(t) of every part of the run
(:func:`centre_velocity_history`: the fluid particles within 0.75 dp of the centre line) against the reference
history: ``uc_history_max_rel_error`` over t ∈ [0.01, 1] s and the early core acceleration (:func:`startup_metrics`);
these, the plug velocity and the plug viscosity (:mod:`postprocess.benchmarks.plug`) are then also checks, with the
thresholds of :data:`THRESHOLDS` (2 %, 25 %, 3 %, 10 %; docs/references.md). Files ``history_<kind>.csv`` (``t,
uc_sph, uc_ref, rel_error, count`` per part) and ``history_ref_<kind>.csv`` (``t, uc_ref``, the reference up to the
last part).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from nnsph.errors import NnsphError, closest
from nnsph.rundir import RunDir
from nnsph.snapshot import TYPE_FLUID

from ..refdata import load_reference_csv, reference_path
from .base import Bins, MetricGroup, ProfileReference, RunView, add_check
from .base import rel as _rel

#: the start-up reference data (package data)
STARTUP_HISTORY_FILE = "lapillonne_poiseuille_centreline_history.csv"
#: max relative error of u_c(t) over t in this window [s]
STARTUP_WINDOW = (0.01, 1.0)
#: default end of the early-acceleration fit [s] (the parts with 0 < t <= it)
ACCEL_TMAX = 0.005
#: "good" thresholds of the Lapillonne A, B rows (docs/references.md)
THRESHOLDS = {"plug_velocity_rel": 0.02, "plug_eta_rel": 0.25, "uc_history_rel": 0.03, "core_acceleration_rel": 0.10}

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
    ``lapillonne_poiseuille_centreline_history.csv`` (package data, :mod:`postprocess.refdata`; Lapillonne et al.
    2025, GMD 18:7059): u_c(t) from rest of one geometry and fluid (first comment line: ρ, g, K [Pa s], τ_y [Pa],
    half-gap a [m]) for several laws, by the method of lines (400 cells across the gap; u_c = the mean of the two
    central cells). Columns: ``uc_hbp_m<M>`` (HBP, n = 1, m = M s), ``uc_bingham_m1e4`` (HBP, m = 1e4 s),
    ``uc_newtonian_K`` (Newtonian, μ = K); ``*_dsph50``: the same in DualSPHysics' convention.

    ``column`` None: the column of the case's law — kinematic/specific ``par`` (:func:`~postprocess.benchmarks.base.law_params`) with
    visco = K/ρ, tau_yield = τ_y/ρ (or a Newtonian phase), hbp_m = M, n = 1, no active viscosity cap, body force
    |g| and half-gap ``a`` equal to the data's within 1e-6 (relative); the ``_dsph50`` columns (another law) are
    taken by name only. ``column`` "none": no history. Returns ({"column", "file", "t" [s], "uc" [m/s, signed
    by g], "accel_theory"}, "") or (None, the reason there is none). The initial core acceleration of a yield-stress
    fluid, once the plug has formed, is g − τ_y/(ρa) (the plug's momentum balance with the yield stress at the
    walls); g for a Newtonian one.
    """
    path = Path(path) if path is not None else reference_path(STARTUP_HISTORY_FILE)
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
    """Start-up metrics of a centre-velocity history (the Lapillonne A/B rows of docs/references.md), ``t`` [s], ``uc`` [m/s]:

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


class StartupGroup(MetricGroup):
    """The start-up history metrics of the module docstring (``startup``: :func:`startup_reference`'s record;
    ``centre`` the channel centre line [m], ``phase`` the compared phase or None) and the Lapillonne checks."""

    def __init__(self, startup: dict, centre: float, phase: int | None):
        self.startup, self.centre, self.phase = startup, centre, phase
        self.tables = ()

    def metrics(self, view: RunView, ref: ProfileReference, bins: Bins, history: bool) -> dict:
        if not history:
            return {}
        startup, ov, kind = self.startup, view.ov, view.kind
        ht, huc, hcount = centre_velocity_history(view.rd, view.ai, view.ci, self.centre, view.dp,
                                                  ov.get("t0", 0.0), self.phase)
        sm, href, snotes = startup_metrics(ht, huc, startup["t"], startup["uc"], startup["accel_theory"],
                                           accel_tmax=ov.get("accel_tmax", ACCEL_TMAX))
        ref.notes.extend(snotes)
        with np.errstate(divide="ignore", invalid="ignore"):
            hrel = np.where(href != 0.0, (huc - href) / np.abs(href), np.nan)
        hist_cols = {"t": ht, "uc_sph": huc, "uc_ref": href, "rel_error": hrel, "count": hcount}
        last = ht[-1] if ht.size else 0.0
        keep = startup["t"] <= last
        keep[np.searchsorted(startup["t"], last):][:1] = True      # and the first reference point beyond
        hist_ref_cols = {"t": startup["t"][keep], "uc_ref": startup["uc"][keep]}
        self.tables = (
            ("history", f"history_{kind}.csv", hist_cols, [
                f"nnsph compare {kind}: centre-line velocity u_c(t) per part (mean flow velocity of the fluid "
                f"particles within 0.75 dp of the centre line) against {startup['column']} of {STARTUP_HISTORY_FILE}",
                "t [s]; uc_sph, uc_ref [m/s] (uc_ref: PCHIP of the reference at t); rel_error = (uc_sph - uc_ref)"
                "/|uc_ref|; count: particles"]),
            ("history_ref", f"history_ref_{kind}.csv", hist_ref_cols, [
                f"nnsph compare {kind}: reference centre-line velocity {startup['column']} of "
                f"{STARTUP_HISTORY_FILE}", "t [s]; uc_ref [m/s]"]))
        return {"uc_history_column": startup["column"], **sm}

    def checks(self, m: dict) -> dict:
        checks = {}
        T = THRESHOLDS
        for metric, thr in (("plug_velocity_rel_error", T["plug_velocity_rel"]),
                            ("plug_eta_rel_error", T["plug_eta_rel"]),
                            ("uc_history_max_rel_error", T["uc_history_rel"]),
                            ("core_acceleration_rel_error", T["core_acceleration_rel"])):
            if metric in m:
                add_check(checks, metric, m[metric], thr)
        return checks
