"""``make validate`` / ``make validate-quick`` / ``make convergence``: run the validation set and tabulate it.

**Per-case configuration** ``cases/<Case>/validate.json`` (a resolution variant ``<Case>Coarse`` / ``<Case>Fine``
without its own file uses its base case's): what the pipeline compares and with which options, and what
``make validate`` measures::

    {
      "label": "Morris Poiseuille start-up",      # the row title
      "check": "compare",                          # compare | hydrostatic | dambreak | lock-exchange | slump
      "analytic": "newtonian-poiseuille",          # check compare: nnpost compare/report --analytic KIND
      "set": {"mode": "steady"},                   #   compare overrides (--set KEY=VALUE), optional
      "nnsolve": ["--threads", "2"],               # extra nnsolve options, optional
      "validation": true,                          # a row of make validate (default true)
      "quick": true,                               # also in make validate-quick (its Coarse variant if any)
      "metrics": [                                 # the rows: thresholds of validation.md §3
        {"name": "steady rel. L2", "key": "rel_l2", "good": 0.02, "ambitious": 0.005},
        {"name": "transient rel. L2 (Part 10)", "key": "rel_l2", "part": 10, "good": 0.03, "ambitious": 0.01}
      ]
    }

``key`` is a dotted path into ``errors.json["metrics"]`` (``interface_0.rel_error``) for ``check: compare``, or a
metric of the other checks (below); a metric with ``part`` is compared at that part (into
``DIROUT/compare_part<N>/``), the others at the last part (``DIROUT/compare/``, the case report's). A value passes
when |value| ≤ the threshold (``"bool": true``: when it is true).

**Other checks** (on the run's snapshots; no analytic kind):

- ``hydrostatic``: ``p_error`` = max over the fluid of |p − ρ_k g (H − z)| / (ρ_k g H) at the last part,
  H = the initial top fluid row + dp/2; ``speed`` = max |v| / sqrt(g H).
- ``dambreak``: ``front_error`` = max over the Koshizuka & Oka (1996) points (``t ≤ t_max``, default 0.70 s: the
  last point lies beyond the 4 m tank) of |x_f − x_data| / x_data, x_f(t) = the largest fluid x + dp/2 measured
  from the column's back wall (the initial smallest fluid x − dp/2, midway between the boundary row and the first
  fluid row), linear between parts; ``below_ritter`` = x_f(t) < L + 2 sqrt(g·2L)·t at every part (t > 0).
  Diagnostics of the experiment's time origin (:func:`dambreak_front_errors`): ``front_speed_error`` (least-squares
  front speed over the data points with t ≥ 0.26 s against the data's), ``front_error_release_corrected`` (the
  same max error with the simulated time shifted by the gate-release delay ΔT = 0.175 of the experiment, in
  T = t·sqrt(2g/L)) and ``front_lead_time`` (the mean lead over t ≥ 0.26 s divided by the data's front speed).
- ``lock-exchange``: ``light_front_error`` = |U − U_light| / U_light, U the least-squares slope of the light-front
  position over ``t_fit`` = [0.5 s, TimeMax] (validation.md §1(f): the constant-speed phase), the front = the third
  smallest x of the light phase (stray particles ignored), U_light = ½ sqrt(g (ρh − ρl) H / ρh) from
  ``lock_exchange_front_speeds_rho1200_1000.csv`` (row H).
- ``slump``: the Bingham slump against Liu & Mei (1989) (validation.md §1(h), :func:`slump_metrics`):
  ``runout_error`` = (x_f,SPH − x_f)/x_f, x_f,SPH = the end of the continuous layer (≥ ``min_layer`` dp thick)
  from the wall at the last part, x_f = [3A/(2 sqrt(2λ))]^(2/3), λ = (τ_y/ρ)/|g_z|; ``deposit_l2`` = rel. L2 of
  the deposit height h(x) against sqrt(2λ(x_f − x)) over the interior of the deposit; ``arrested`` = the front
  speed at the last part below 1e-3 of its peak and the fluid not stopped by a wall ahead. Options: ``"slump":
  {...}`` (:data:`SLUMP_OPTIONS`).

**Runs** go through the Makefile pattern rules (``make OUT=<out> CASES_DIR=<cases> <out>/<Case>/report/index.html``:
gencase → nnsolve → nnpost report, incremental). A case whose pipeline fails (e.g. the solver does not support a
feature yet) becomes a ``not run: <nnsolve's error line>`` row, never a pass.

**Outputs** (``out/validation/``): ``summary.json`` (the rows), ``table.md`` (the markdown table) and
``index.html`` (the same table, linking each case's report); with ``--readme FILE`` (the Makefile passes
README.md) the table also replaces the block of its mode between :func:`readme_markers` in FILE.
``make convergence CASE=<Case>`` writes ``out/convergence/<Case>/``: ``convergence.json``, ``table.md`` and
``convergence.png`` (error vs dp of the Coarse / base / Fine variants and the observed order
log(e₁/e₂)/log(dp₁/dp₂)).
"""

from __future__ import annotations

import html
import json
import math
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from nnsph.errors import NnsphError
from nnsph.fileio import write_text_atomic
from nnsph.rundir import RunDir
from nnsph.snapshot import TYPE_FLUID

CONFIG = "validate.json"
VARIANT = re.compile(r"(Coarse|Fine)$")
CHECKS = ("compare", "hydrostatic", "dambreak", "lock-exchange", "slump")
REFERENCE = Path(__file__).resolve().parent.parent / "tests" / "data" / "reference"


# =================================================================================================================
# configuration
# =================================================================================================================

def base_name(case: str) -> str:
    """The base case of a resolution variant (``CaseXCoarse`` → ``CaseX``)."""
    return VARIANT.sub("", case)


def config_path(case: str, cases_dir="cases") -> Path | None:
    """``cases/<case>/validate.json``, else the base case's, else None."""
    for name in (case, base_name(case)):
        p = Path(cases_dir) / name / CONFIG
        if p.is_file():
            return p
    return None


def load_config(case: str, cases_dir="cases") -> dict:
    """The validation configuration of ``case`` ({} when it has none). Bad JSON or keys: one-line NnsphError."""
    path = config_path(case, cases_dir)
    if path is None:
        return {}
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise NnsphError(f"{path}:{e.lineno}: invalid JSON: {e.msg}") from None
    known = {"label", "check", "analytic", "set", "nnsolve", "validation", "quick", "metrics", "t_max", "t_fit",
             "notes", "slump"}
    for key in cfg:
        if key not in known:
            from nnsph.errors import closest
            raise NnsphError(f"{path}: unknown key '{key}'{closest(key, known)}")
    check = cfg.setdefault("check", "compare" if "analytic" in cfg else None)
    if check is not None and check not in CHECKS:
        raise NnsphError(f"{path}: check '{check}' is not one of {', '.join(CHECKS)}")
    if check == "compare" and "analytic" not in cfg:
        raise NnsphError(f"{path}: check 'compare' needs 'analytic'")
    for m in cfg.get("metrics", []):
        if "key" not in m or "good" not in m:
            raise NnsphError(f"{path}: every metric needs 'key' and 'good'")
    cfg["_path"] = str(path)
    return cfg


def stage_args(case: str, stage: str, cases_dir="cases") -> list[str]:
    """Command-line options of a pipeline stage for the Makefile: ``nnsolve`` or ``report``."""
    cfg = load_config(case, cases_dir)
    if stage == "nnsolve":
        return [str(a) for a in cfg.get("nnsolve", [])]
    if stage == "report":
        if cfg.get("check") != "compare":
            return []
        args = ["--analytic", cfg["analytic"]]
        for k, v in cfg.get("set", {}).items():
            args += ["--set", f"{k}={v}"]
        return args
    raise NnsphError(f"unknown stage '{stage}' (nnsolve or report)")


def validation_set(quick: bool, cases_dir="cases") -> list[tuple[str, str, dict]]:
    """[(base case, case to run, config)] of ``make validate`` (base resolution) or ``validate-quick`` (the Coarse
    variant where there is one); a quick-excluded case has ``None`` as the case to run."""
    rows = []
    for p in sorted(Path(cases_dir).glob(f"*/{CONFIG}")):
        base = p.parent.name
        if VARIANT.search(base):
            continue
        cfg = load_config(base, cases_dir)
        if not cfg.get("validation", True):
            continue
        run = base
        if quick:
            coarse = f"{base}Coarse"
            run = coarse if (Path(cases_dir) / coarse / f"{coarse}_Def.xml").is_file() else base
            if not cfg.get("quick", True):
                run = None
        rows.append((base, run, cfg))
    return rows


# =================================================================================================================
# running a case (through the Makefile) and measuring it
# =================================================================================================================

def run_case(case: str, out="out", make=None, cases_dir="cases") -> tuple[bool, str]:
    """``make OUT=<out> CASES_DIR=<cases_dir> <out>/<case>/report/index.html`` (the Makefile's variables: the case
    directories and the output tree may be elsewhere, e.g. a test's); (ok, reason) where reason is the failing
    tool's error line. Make exports command-line variables to the recipes, so the stage options
    (``python -m postprocess.validate args``) are read from ``CASES_DIR`` too."""
    make = make or os.environ.get("MAKE", "make")
    target = f"{out}/{case}/report/index.html"
    proc = subprocess.run([make, "--no-print-directory", f"OUT={out}", f"CASES_DIR={cases_dir}", target],
                          capture_output=True, text=True)
    if proc.returncode == 0:
        return True, ""
    # the tools' one-line error; else the last line the failing command wrote to stderr (a traceback's last line,
    # a signal) with make's own message
    lines = proc.stderr.splitlines()
    err = [ln for ln in lines if re.match(r"^(gencase|nnsolve|nnpost): error:", ln)]
    if err:
        return False, err[-1].strip()
    made = [ln.strip() for ln in lines if ln.startswith(("make: ***", "make[", "gmake"))]
    other = [ln.strip() for ln in lines if ln.strip() and not ln.startswith(("make: ***", "make[", "gmake"))]
    reason = "; ".join(x for x in (other[-1] if other else "", made[-1] if made else "") if x)
    return False, reason or f"make exit {proc.returncode}"


def _lookup(d: dict, key: str):
    for part in key.split("."):
        if not isinstance(d, dict) or part not in d:
            raise NnsphError(f"metric '{key}' is not in errors.json")
        d = d[part]
    return d


def _metrics_compare(rd: RunDir, cfg: dict) -> dict:
    """{(key, part): value} from the compare/errors.json of the case's report (and extra compares at parts)."""
    from .compare import compare

    values = {}
    main = json.loads((rd.path / "compare" / "errors.json").read_text(encoding="utf-8"))
    for m in cfg.get("metrics", []):
        part = m.get("part")
        if part is None:
            res = main
        else:
            numbers = rd.part_numbers()
            if part not in numbers:
                raise NnsphError(f"part {part} is not in the run (parts {min(numbers)}..{max(numbers)})")
            res = compare(rd, cfg["analytic"], cfg.get("set", {}), part=numbers.index(part),
                          outdir=rd.path / f"compare_part{part}")
        values[(m["key"], part)] = float(_lookup(res["metrics"], m["key"]))
    return values


def hydrostatic_metrics(rd: RunDir) -> dict:
    """``p_error`` = max |p − ρ_k g (H − z)|/(ρ_k g H) over the fluid at the last part, ``speed`` = max|v|/sqrt(gH)
    (H = initial top fluid row + dp/2; ρ_k the particle's phase density; g = |gravity_z|)."""
    case, first, snap = rd.case, rd.read(0), rd.read(-1)
    dp, g = case.constants.dp, abs(case.constants.gravity[2])
    f0 = first["type"] == TYPE_FLUID
    H = float(first["pos"][f0, 2].max()) + 0.5 * dp
    f = snap["type"] == TYPE_FLUID
    rho_k = np.array([p.rhop for p in case.phases])[snap["phase"][f]]
    z = snap["pos"][f, 2]
    p_ref = rho_k * g * (H - z)
    p_err = float(np.max(np.abs(snap["press"][f] - p_ref) / (rho_k * g * H)))
    speed = float(np.max(np.linalg.norm(snap["vel"][f], axis=1)) / math.sqrt(g * H))
    return {"p_error": p_err, "speed": speed, "H": H, "time": snap.time}


#: Gate-release delay of the Martin & Moyce (1952) column-collapse experiment (the Koshizuka & Oka data) in its time
#: unit T = t·sqrt(2g/L): the shift Lethe's VOF dam-break example applies before comparing (``time_correction``,
#: chaos-polymtl/lethe examples/multiphysics/dam-break/dam-break-2d.py); 0.0395 s for L = 1 m.
RELEASE_DELAY_T = 0.175

#: Start of the constant-speed stage of the front in the data (t ≥ 0.26 s for L = 1 m: T ≥ 1.15)
FRONT_SPEED_T0 = 0.26


def koshizuka_oka_data() -> tuple[np.ndarray, np.ndarray]:
    """(t [s], front x [m]) of Koshizuka & Oka (1996) for the 1 m × 2 m column."""
    from .compare import load_reference_csv

    _, d = load_reference_csv(REFERENCE / "dambreak_koshizuka_oka_1996.csv")
    return d["t_L1m"], d["x_L1m"]


def dambreak_front_errors(ts, xs, t_max: float = 0.70, L: float = 1.0, g: float = 9.81) -> dict:
    """Front x_f(ts) [m from the column's back wall] of a dam break against Koshizuka & Oka (1996), t ≤ t_max:

    - ``front_error``: max |x_f − x_data|/x_data over the data points (x_f linear in t between samples);
    - ``below_ritter``: x_f < L + 2 sqrt(g·2L) t (Ritter 1892, ideal fluid) at every sample with t > 0;
    - ``front_speed`` / ``front_speed_data`` / ``front_speed_error``: least-squares slopes of x_f and of the data
      over the data points with t ≥ :data:`FRONT_SPEED_T0` (independent of the time origin);
    - ``front_lead_time``: mean (x_f − x_data) over those points / the data's speed [s];
    - ``front_error_release_corrected``: ``front_error`` of x_f(t − Δt), Δt = :data:`RELEASE_DELAY_T`/sqrt(2g/L),
      the experiment's gate-release delay."""
    ts, xs = np.asarray(ts, float), np.asarray(xs, float)
    td, xd = koshizuka_oka_data()
    sel = td <= min(t_max, ts[-1])
    if not sel.any():
        raise NnsphError(f"the run ends at t = {ts[-1]:g} s, before the first data point")
    td, xd = td[sel], xd[sel]
    x_sph = np.interp(td, ts, xs)
    rel = np.abs(x_sph - xd) / xd
    ritter = L + 2.0 * math.sqrt(g * 2.0 * L) * ts
    later = ts > 0
    k = int(np.argmax(rel))
    out = {"front_error": float(rel.max()), "front_error_time": float(td[k]),
           "below_ritter": bool(np.all(xs[later] < ritter[later])), "points": int(sel.sum())}
    w = td >= FRONT_SPEED_T0
    if w.sum() >= 3:
        u_sph = float(np.polyfit(td[w], x_sph[w], 1)[0])
        u_dat = float(np.polyfit(td[w], xd[w], 1)[0])
        out.update(front_speed=u_sph, front_speed_data=u_dat, front_speed_error=(u_sph - u_dat) / u_dat,
                   front_lead_time=float(np.mean(x_sph[w] - xd[w]) / u_dat))
    delay = RELEASE_DELAY_T / math.sqrt(2.0 * g / L)
    shifted = np.interp(td - delay, ts, xs)
    out["front_error_release_corrected"] = float(np.max(np.abs(shifted - xd) / xd))
    out["release_delay"] = delay
    return out


def dambreak_metrics(rd: RunDir, t_max: float = 0.70, L: float = 1.0) -> dict:
    """Front x_f(t) = max fluid x + dp/2 − x_wall per part vs Koshizuka & Oka (1996) for t ≤ t_max, x_wall = the
    column's back wall (initial min fluid x − dp/2); the metrics of :func:`dambreak_front_errors`."""
    dp, g = rd.case.constants.dp, abs(rd.case.constants.gravity[2])
    ts, xs = [], []
    x_wall = None
    for i in range(len(rd.parts)):
        s = rd.read(i, fields=["pos", "type"])
        x = s["pos"][s["type"] == TYPE_FLUID, 0]
        if x_wall is None:
            x_wall = float(x.min()) - 0.5 * dp
        ts.append(s.time)
        xs.append(float(x.max()) + 0.5 * dp - x_wall)
    out = dambreak_front_errors(ts, xs, t_max, L, g)
    out.update(x_wall=x_wall, front=list(zip(ts, xs)))
    return out


def lock_exchange_metrics(rd: RunDir, t_fit=(0.5, None)) -> dict:
    """Light-front speed (slope of the third smallest light-phase x over t_fit) vs U_light (module docstring)."""
    from .compare import load_reference_csv

    _, d = load_reference_csv(REFERENCE / "lock_exchange_front_speeds_rho1200_1000.csv")
    case = rd.case
    light = int(np.argmin([p.rhop for p in case.phases]))
    first = rd.read(0, fields=["pos", "type"])
    zf = first["pos"][first["type"] == TYPE_FLUID, 2]
    H = float(zf.max() - zf.min()) + case.constants.dp
    ts, xs = [], []
    for i in range(len(rd.parts)):
        s = rd.read(i, fields=["pos", "type", "phase"])
        sel = (s["type"] == TYPE_FLUID) & (s["phase"] == light)
        x = np.sort(s["pos"][sel, 0])
        ts.append(s.time)
        xs.append(float(x[min(2, len(x) - 1)]))
    ts, xs = np.array(ts), np.array(xs)
    t0, t1 = t_fit[0], (t_fit[1] if t_fit[1] is not None else ts[-1])
    w = (ts >= t0) & (ts <= t1)
    if w.sum() < 3:
        raise NnsphError(f"fewer than 3 parts in the fit window [{t0}, {t1}] s (run ends at {ts[-1]:g} s)")
    U = -float(np.polyfit(ts[w], xs[w], 1)[0])
    u_ref = float(np.interp(H, d["H"], d["U_light"]))
    return {"light_front_speed": U, "U_light": u_ref, "H": H, "light_front_error": abs(U - u_ref) / u_ref,
            "fit_window": [t0, t1], "front": list(zip(ts.tolist(), xs.tolist()))}


# -- Bingham slump (validation.md §1(h)) ---------------------------------------------------------------------------

#: options of ``check: slump`` (``"slump": {...}`` in validate.json) and their defaults
SLUMP_OPTIONS = {
    "min_layer": 1.0,        # a column (dp wide) belongs to the layer when its thickness is >= min_layer * dp
    "max_gap": 1,            # columns thinner than that bridged inside the layer (lattice disorder)
    "arrest_ratio": 1e-3,    # arrested: front speed at the last part < arrest_ratio * its peak (validation.md §1(h))
    "profile_bin": 4.0,      # deposit-profile bin width [dp]
    "interior": [0.05, 0.9],  # the deposit's interior, in units of the theoretical runout x_f
    "front_region": 2.0,     # the front speed = mean u_x of the fluid within this many dp behind the front
}


def liu_mei_runout(area: float, lam: float) -> float:
    """Arrested runout of a 2D yield-stress release of area ``area`` [m²] against a wall (Liu & Mei 1989, shallow
    theory, validation.md §1(h)): x_f = [3A/(2 sqrt(2λ))]^(2/3), λ = τ_y/(ρg) [m] (τ_y/ρ: the specific yield
    stress). From A = ∫₀^x_f sqrt(2λ(x_f − x)) dx = (2/3) sqrt(2λ) x_f^(3/2)."""
    return (3.0 * area / (2.0 * math.sqrt(2.0 * lam))) ** (2.0 / 3.0)


def liu_mei_height(x, x_f: float, lam: float) -> np.ndarray:
    """Deposit height h(x) = sqrt(2λ(x_f − x)) for 0 ≤ x ≤ x_f (0 beyond), from ρ g h |dh/dx| = τ_y [m]."""
    return np.sqrt(2.0 * lam * np.clip(x_f - np.asarray(x, dtype=float), 0.0, None))


def liu_mei_height_mean(a, b, x_f: float, lam: float) -> np.ndarray:
    """Mean of :func:`liu_mei_height` over [a, b] (exact: (2/3) sqrt(2λ) [(x_f−a)^1.5 − (x_f−b)^1.5]/(b − a))."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    da, db = np.clip(x_f - a, 0.0, None), np.clip(x_f - b, 0.0, None)
    return (2.0 / 3.0) * math.sqrt(2.0 * lam) * (da ** 1.5 - db ** 1.5) / (b - a)


def slump_front(x, dp: float, min_layer: float = 1.0, max_gap: int = 1) -> float:
    """Front of a 2D layer on a floor from the wall x = 0: the right edge of the last dp-wide column of the layer
    that starts at the wall, a column belonging to it when its thickness (particles × dp²/dp, the 2D particle
    area over the column width) is ≥ ``min_layer``·dp; up to ``max_gap`` thinner columns in a row are bridged.
    Detached fluid (a splash, a torn-off piece) beyond a wider gap is not the front. ``x``: fluid x measured from
    the wall [m]."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return 0.0
    ncol = int(np.floor(max(x.max(), 0.0) / dp)) + 1
    counts = np.bincount(np.clip(np.floor(x / dp).astype(np.int64), 0, None), minlength=ncol)
    filled = counts * dp >= min_layer * dp * (1.0 - 1e-9)
    last, gap = -1, 0
    for i, f in enumerate(filled):
        if f:
            last, gap = i, 0
        else:
            gap += 1
            if gap > max_gap:
                break
    return (last + 1) * dp


def slump_deposit_profile(x, dp: float, x_f: float, lam: float, bin_dp: float = 4.0,
                          interior=(0.05, 0.9)) -> dict:
    """Deposit height per bin (``bin_dp``·dp wide, from the wall) against the shallow solution over the interior
    ``interior`` (fractions of the theoretical runout ``x_f``): h_sph = particles × dp² / width (2D), h_ref = the
    exact bin mean of :func:`liu_mei_height`; ``deposit_l2`` = ‖h_sph − h_ref‖₂/‖h_ref‖₂ over the bins inside."""
    w = bin_dp * dp
    k0, k1 = int(math.ceil(interior[0] * x_f / w - 1e-9)), int(math.floor(interior[1] * x_f / w + 1e-9))
    if k1 - k0 < 2:
        raise NnsphError(f"slump: fewer than 2 profile bins of {w:g} m in the deposit interior "
                         f"[{interior[0]:g}, {interior[1]:g}]·x_f (x_f = {x_f:g} m)")
    edges = np.arange(k0, k1 + 1) * w
    counts, _ = np.histogram(np.asarray(x, dtype=float), bins=edges)
    h_sph = counts * dp * dp / w
    h_ref = liu_mei_height_mean(edges[:-1], edges[1:], x_f, lam)
    return {"x": (0.5 * (edges[:-1] + edges[1:])).tolist(), "h_sph": h_sph.tolist(), "h_ref": h_ref.tolist(),
            "deposit_l2": float(np.linalg.norm(h_sph - h_ref) / np.linalg.norm(h_ref)),
            "deposit_max_rel": float(np.max(np.abs(h_sph - h_ref)) / np.max(h_ref)),
            "bin_width": w}


def slump_metrics(rd: RunDir, **options) -> dict:
    """Bingham slump against Liu & Mei (1989) (validation.md §1(h)), a 2D release against the wall at the initial
    smallest fluid x − dp/2, on the floor at the initial smallest fluid z − dp/2:

    - ``runout`` = :func:`slump_front` of the last part, ``runout_theory`` = :func:`liu_mei_runout` with A = the
      fluid particles × dp² of the first part and λ = (τ_y/ρ)/|g_z|; ``runout_error`` = (runout − x_f)/x_f;
      ``x_max`` (the largest fluid x + dp/2) and ``detached_fraction`` (fluid beyond the front) beside it;
    - ``deposit_l2``: :func:`slump_deposit_profile` of the last part against h(x) = sqrt(2λ(x_f − x));
    - arrest (the comparison holds once the front speed is below ``arrest_ratio`` of its peak): ``front_speed``
      per part = the mean u_x of the fluid within ``front_region``·dp behind the front (the front position itself
      moves in dp steps); ``front_speed_ratio`` = |front speed at the last part| / its peak over the run;
      ``front_blocked`` = the fluid reaches within 2 dp of a wall ahead (the end of the tank stopped it);
      ``arrested`` = ratio < arrest_ratio and not blocked; ``arrest_time`` = the first part where it held
      (None if never). ``max_speed_ratio`` = max |v| at the last part / its peak over the run (diagnostic).
    """
    unknown = set(options) - set(SLUMP_OPTIONS)
    if unknown:
        from nnsph.errors import closest
        key = sorted(unknown)[0]
        raise NnsphError(f"slump: unknown option '{key}'{closest(key, SLUMP_OPTIONS)}")
    opt = {**SLUMP_OPTIONS, **options}
    case = rd.case
    c = case.constants
    if c.dim != 2:
        raise NnsphError("slump: the check is 2D (x along the floor, z up)")
    dp, g = float(c.dp), abs(float(c.gravity[2]))
    first = rd.read(0, fields=["pos", "type", "phase"])
    f0 = first["type"] == TYPE_FLUID
    x_wall = float(first["pos"][f0, 0].min()) - 0.5 * dp
    z_floor = float(first["pos"][f0, 2].min()) - 0.5 * dp
    phases = {int(p) for p in np.unique(first["phase"][f0])}
    tauy = [case.phases[p].tau_yield for p in phases] if case.phases else [0.0]
    if len(set(tauy)) != 1 or tauy[0] <= 0.0:
        raise NnsphError("slump: needs one yield-stress fluid (phase tau_yield > 0)")
    lam = tauy[0] / g
    area = float(f0.sum()) * dp * dp
    x_th = liu_mei_runout(area, lam)
    # the walls ahead of the release: boundary particles beyond it, above the floor
    b0 = ~f0
    ahead = first["pos"][b0, 0][(first["pos"][b0, 0] > float(first["pos"][f0, 0].max()) + 0.5 * dp)
                                & (first["pos"][b0, 2] > z_floor)]
    x_end = float(ahead.min()) - 0.5 * dp - x_wall if ahead.size else math.inf

    ts, fronts, ufront, vmax = [], [], [], []
    x_last = None
    for i in range(len(rd.parts)):
        s = rd.read(i, fields=["pos", "vel", "type"])
        f = s["type"] == TYPE_FLUID
        x = s["pos"][f, 0] - x_wall
        xf = slump_front(x, dp, opt["min_layer"], opt["max_gap"])
        near = (x >= xf - opt["front_region"] * dp) & (x <= xf)
        ts.append(s.time)
        fronts.append(xf)
        ufront.append(float(np.mean(s["vel"][f, 0][near])) if near.any() else 0.0)
        vmax.append(float(np.max(np.linalg.norm(s["vel"][f], axis=1))) if f.any() else 0.0)
        x_last = x
    ufront = np.abs(np.array(ufront))
    peak = float(ufront.max())
    ratio = ufront / peak if peak > 0 else np.full(len(ufront), math.inf)
    blocked = bool(x_last.max() + 0.5 * dp >= x_end - 2.0 * dp)
    below = np.nonzero(ratio < opt["arrest_ratio"])[0]
    below = below[below > int(np.argmax(ufront))]
    xf = fronts[-1]
    out = {
        "runout": xf, "runout_theory": x_th, "runout_error": (xf - x_th) / x_th,
        "x_max": float(x_last.max()) + 0.5 * dp, "detached_fraction": float(np.mean(x_last > xf)),
        "runout_bias_layer": (opt["min_layer"] * dp) ** 2 / (2.0 * lam),
        "wall_height_theory": float(liu_mei_height(0.0, x_th, lam)), "lambda": lam, "area": area,
        "x_wall": x_wall, "z_floor": z_floor, "x_end_wall": x_end if math.isfinite(x_end) else None,
        "front_speed_peak": peak, "front_speed_last": float(ufront[-1]),
        "front_speed_ratio": float(ratio[-1]), "max_speed_ratio": vmax[-1] / max(vmax) if max(vmax) > 0 else None,
        "front_blocked": blocked,
        "arrested": bool(ratio[-1] < opt["arrest_ratio"] and not blocked),
        "arrest_time": float(ts[below[0]]) if below.size else None, "time": ts[-1],
        "options": opt,
    }
    prof = slump_deposit_profile(x_last, dp, x_th, lam, opt["profile_bin"], opt["interior"])
    out.update(deposit_l2=prof.pop("deposit_l2"), deposit_max_rel=prof.pop("deposit_max_rel"), profile=prof,
               front=[list(r) for r in zip(ts, fronts, ufront.tolist())])
    return out


def measure(case: str, cfg: dict, out="out") -> dict:
    """{(key, part): value} of the configured metrics of a finished run ``out/<case>``."""
    rd = RunDir(Path(out) / case)
    check = cfg["check"]
    if check == "compare":
        return _metrics_compare(rd, cfg)
    if check == "hydrostatic":
        vals = hydrostatic_metrics(rd)
    elif check == "dambreak":
        vals = dambreak_metrics(rd, cfg.get("t_max", 0.70))
    elif check == "slump":
        vals = slump_metrics(rd, **cfg.get("slump", {}))
    else:
        tf = cfg.get("t_fit", [0.5, None])
        vals = lock_exchange_metrics(rd, tuple(tf))
    write_text_atomic(rd.path / "compare" / f"{check}.json", json.dumps(vals, indent=2) + "\n")
    return {(m["key"], None): vals[m["key"]] for m in cfg.get("metrics", [])}


def _status(value, m) -> tuple[str, bool, bool | None]:
    if m.get("bool"):
        ok = bool(value)
        return ("pass" if ok else "FAIL"), ok, None
    good = abs(value) <= m["good"] if math.isfinite(value) else False
    amb = None if m.get("ambitious") is None else bool(math.isfinite(value) and abs(value) <= m["ambitious"])
    return ("pass" if good else "FAIL"), good, amb


# =================================================================================================================
# the driver
# =================================================================================================================

def validate(quick: bool = False, out="out", cases_dir="cases", only=None, run=True, make=None) -> dict:
    """Run (``run``) and measure the validation set; write ``out/validation/{summary.json,table.md,index.html}``.

    ``only``: base case names to restrict to. Returns the summary dict.
    """
    t_start = time.time()
    rows = []
    for base, case, cfg in validation_set(quick, cases_dir):
        if only and base not in only:
            continue
        label = cfg.get("label", base)
        metrics = cfg.get("metrics", [])

        def add(m, **kw):
            rows.append({"case": base, "run": case, "label": label, "metric": m.get("name", m["key"]),
                         "key": m["key"], "part": m.get("part"), "good": m.get("good"),
                         "ambitious": m.get("ambitious"), "bool": bool(m.get("bool")),
                         "report": f"../{case}/report/index.html" if case else None, **kw})

        if case is None:
            for m in metrics:
                add(m, status="not run: full validation only (make validate)", value=None, pass_good=None,
                    pass_ambitious=None, seconds=None)
            continue
        t0 = time.time()
        if run:
            ok, reason = run_case(case, out, make, cases_dir)
        else:
            ok, reason = (Path(out) / case / "report" / "index.html").is_file(), "no run (collect only)"
        seconds = time.time() - t0
        if not ok:
            for m in metrics:
                add(m, status=f"not run: {reason}", value=None, pass_good=None, pass_ambitious=None,
                    seconds=round(seconds, 1))
            continue
        try:
            values = measure(case, cfg, out)
        except (NnsphError, OSError, ValueError) as e:
            for m in metrics:
                add(m, status=f"not evaluated: {e}", value=None, pass_good=None, pass_ambitious=None,
                    seconds=round(seconds, 1))
            continue
        for m in metrics:
            v = values[(m["key"], m.get("part"))]
            st, good, amb = _status(v, m)
            add(m, status=st, value=(bool(v) if m.get("bool") else v), pass_good=good, pass_ambitious=amb,
                seconds=round(seconds, 1))
    summary = {"mode": "quick" if quick else "full", "generated": time.strftime("%Y-%m-%d %H:%M:%S UTC",
                                                                                time.gmtime()),
               "wall_time_s": round(time.time() - t_start, 1), "rows": rows,
               "counts": {"pass": sum(r["pass_good"] is True for r in rows),
                          "fail": sum(r["pass_good"] is False for r in rows),
                          "not_run": sum(r["pass_good"] is None for r in rows)}}
    vdir = Path(out) / "validation"
    write_text_atomic(vdir / "summary.json", json.dumps(summary, indent=2) + "\n")
    write_text_atomic(vdir / "table.md", table_markdown(summary))
    write_text_atomic(vdir / "index.html", table_html(summary))
    return summary


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.3g}"


def _result(r) -> str:
    if r["pass_good"] is None:
        return r["status"]
    s = "pass" if r["pass_good"] else "**FAIL**"
    if r["pass_ambitious"]:
        s += " (ambitious)"
    return s


def table_markdown(summary: dict) -> str:
    """The validation table in markdown (one row per case metric)."""
    c = summary["counts"]
    lines = [f"Validation ({summary['mode']}, {summary['generated']}; {c['pass']} pass, {c['fail']} fail, "
             f"{c['not_run']} not run; {summary['wall_time_s']:.0f} s)", "",
             "| case (run) | check | metric | value | good | ambitious | result |", "|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        lines.append(f"| {r['case']} ({r['run'] or '—'}) | {r['label']} | {r['metric']} | {_fmt(r['value'])} | "
                     f"{_fmt(r['good']) if not r['bool'] else 'true'} | {_fmt(r['ambitious'])} | "
                     f"{_result(r).replace('|', '/')} |")
    return "\n".join(lines) + "\n"


def readme_markers(mode: str) -> tuple[str, str]:
    """The comment lines that delimit the generated table of ``mode`` (``quick`` / ``full``) in a README."""
    return f"<!-- validation-table:{mode} (generated by nnpost validate --readme; do not edit) -->", \
        f"<!-- /validation-table:{mode} -->"


def update_readme(path, summary: dict) -> None:
    """Replace the block between :func:`readme_markers` of the summary's mode in the markdown file ``path`` by
    :func:`table_markdown` (atomic write). A README without the markers is an error naming them."""
    path = Path(path)
    begin, end = readme_markers(summary["mode"])
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise NnsphError(f"{path}: cannot read: {e.strerror}") from None
    i = text.find(begin)
    j = text.find(end, i + len(begin)) if i >= 0 else -1     # the end marker that closes this block
    if j < 0:
        raise NnsphError(f"{path}: no generated-table block: add the lines '{begin}' and '{end}'")
    new = text[: i + len(begin)] + "\n\n" + table_markdown(summary) + "\n" + text[j:]
    write_text_atomic(path, new)


def table_html(summary: dict) -> str:
    """A self-contained HTML page with the table; each case links its report."""
    e = html.escape
    c = summary["counts"]
    rows = []
    for r in summary["rows"]:
        cls = {True: "pass", False: "fail", None: "notrun"}[r["pass_good"]]
        link = (f'<a href="{e(r["report"])}">{e(r["run"])}</a>' if r["report"] and r["pass_good"] is not None
                else e(r["run"] or "—"))
        res = _result(r).replace("**", "")
        rows.append(f"<tr class='{cls}'><td>{e(r['case'])}</td><td>{link}</td><td>{e(r['label'])}</td>"
                    f"<td>{e(r['metric'])}</td><td>{e(_fmt(r['value']))}</td>"
                    f"<td>{e(_fmt(r['good']) if not r['bool'] else 'true')}</td><td>{e(_fmt(r['ambitious']))}</td>"
                    f"<td>{e(res)}</td></tr>")
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>nnsph validation ({e(summary['mode'])})</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;
padding:3px 8px;text-align:left}}tr.pass td:last-child{{color:#070}}tr.fail td:last-child{{color:#b00;
font-weight:bold}}tr.notrun td{{color:#777}}</style></head><body>
<h1>nnsph validation — {e(summary['mode'])}</h1>
<p>{e(summary['generated'])}: {c['pass']} pass, {c['fail']} fail, {c['not_run']} not run
({summary['wall_time_s']:.0f} s). Thresholds: reference/validation.md §3 ("good" decides pass/fail).</p>
<table><tr><th>case</th><th>run (report)</th><th>check</th><th>metric</th><th>value</th><th>good</th>
<th>ambitious</th><th>result</th></tr>
{chr(10).join(rows)}
</table></body></html>
"""


# =================================================================================================================
# convergence
# =================================================================================================================

def convergence(case: str, out="out", cases_dir="cases", run=True, make=None) -> dict:
    """Coarse / base / Fine variants of ``case``: the first metric of its config at each, the observed orders,
    ``out/convergence/<case>/{convergence.json,table.md,convergence.png}``."""
    from nnsph.case import load_case

    base = base_name(case)
    cfg = load_config(base, cases_dir)
    if not cfg.get("metrics"):
        raise NnsphError(f"{base}: no {CONFIG} with metrics")
    variants = [v for v in (f"{base}Coarse", base, f"{base}Fine")
                if (Path(cases_dir) / v / f"{v}_Def.xml").is_file()]
    if len(variants) < 2:
        raise NnsphError(f"{base}: needs at least two resolution variants (has {', '.join(variants)})")
    m = cfg["metrics"][0]
    pts = []
    for v in variants:
        ok, reason = run_case(v, out, make, cases_dir) if run else (True, "")
        if not ok:
            raise NnsphError(f"{v}: not run: {reason}")
        dp = load_case(Path(out) / v / f"{v}.xml").constants.dp
        pts.append({"case": v, "dp": dp, "value": measure(v, cfg, out)[(m["key"], m.get("part"))]})
    for a, b in zip(pts, pts[1:]):
        b["order"] = (math.log(abs(a["value"]) / abs(b["value"])) / math.log(a["dp"] / b["dp"])
                      if a["value"] and b["value"] else None)
    res = {"case": base, "metric": m.get("name", m["key"]), "key": m["key"], "points": pts}
    d = Path(out) / "convergence" / base
    write_text_atomic(d / "convergence.json", json.dumps(res, indent=2) + "\n")
    lines = [f"| case | dp [m] | {res['metric']} | observed order |", "|---|---|---|---|"]
    lines += [f"| {p['case']} | {p['dp']:.4g} | {p['value']:.4g} | {_fmt(p.get('order'))} |" for p in pts]
    write_text_atomic(d / "table.md", "\n".join(lines) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    dps = np.array([p["dp"] for p in pts])
    vals = np.abs([p["value"] for p in pts])
    ax.loglog(dps, vals, "o-", label=res["metric"])
    for order in (1, 2):
        ax.loglog(dps, vals[-1] * (dps / dps[-1]) ** order, ":", label=f"order {order}")
    ax.set_xlabel("dp [m]")
    ax.set_ylabel(res["metric"])
    ax.set_title(base)
    ax.legend()
    fig.tight_layout()
    fig.savefig(d / "convergence.png", dpi=100)
    plt.close(fig)
    return res


# =================================================================================================================
# `python -m postprocess.validate args CASE STAGE` (for the Makefile)
# =================================================================================================================

def _main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        if len(argv) == 3 and argv[0] == "args":
            # CASES_DIR: the Makefile's variable, in the environment when given on make's command line (run_case)
            cases_dir = os.environ.get("CASES_DIR") or "cases"
            print(" ".join(shlex.quote(a) for a in stage_args(argv[1], argv[2], cases_dir)))
            return 0
        raise NnsphError("usage: [CASES_DIR=cases] python -m postprocess.validate args CASE nnsolve|report")
    except NnsphError as e:
        print(f"validate: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_main())
