"""Synthetic run directories for post-processing tests (reusable by any test module).

:func:`make_channel_run` writes what ``nnsolve`` leaves behind — ``Run.xml``, ``data/Part_NNNN.npz``,
``data/PartOut_NNNN.npz`` and ``Run.csv`` — for a plane channel between two walls whose fields are *known
functions* of position and time, so that a post-processor's output can be checked exactly:

- fluid on a regular lattice x = (i+½)dp, [y = (j+½)dp,] z = (k+½)dp, 0 < z < H; three wall layers below z = 0 and
  above z = H (type fixed, mkbound 0);
- ``i`` fluid particles (the first fluid ids, at x = dp/2 from the bottom up) are excluded during interval ``i``:
  they are in ``data/PartOut_000i.npz`` and missing from later parts;
- two phases: phase 0 (mkfluid 0) for z < H/2, phase 1 (mkfluid 1) above, with densities ``rho0`` and ``rho1``;
- ``vel = (u(z, t), 0, 0)`` with u = U(t)·4z(H−z)/H² and U(t) = umax·(1 − exp(−t/tau)) (or a given profile);
- ``rho = ρ_k + drho·z/H`` (a linear field), ``press`` from Tait with B_k = cs0²ρ_k/γ;
- ``shear_rate = |du/dz|``; ``eta = ν_k + τ_k·(1 − exp(−m·γ̇))/γ̇`` (HBP, n = 1); ``yielded = γ̇ > 0.1``.

Use it as a library (``from rundir_factory import make_channel_run``) or through the ``channel_run`` fixture
(``from rundir_factory import channel_run``, or list it in a ``conftest.py``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from conftest import make_case, make_constants, make_phase, write_run
from nnsph.case import Block, Case
from nnsph.snapshot import TYPE_FIXED, TYPE_FLUID

RUN_CSV_COLUMNS = ("time", "steps", "dt_min", "dt_mean", "dt_max", "particles", "excluded", "wall_time",
                   "particle_steps_per_s", "eta_max", "dt_limit")


@dataclass
class ChannelRun:
    """What :func:`make_channel_run` wrote, and the exact fields it wrote."""

    path: Path
    case: Case
    times: list[float]
    H: float
    umax: float
    tau: float
    drho: float
    rho_phase: tuple[float, ...]
    nu_phase: tuple[float, ...]
    tauy_phase: tuple[float, ...]
    hbp_m: float
    excluded_per_part: list[int] = field(default_factory=list)
    velocity: Callable | None = None

    def U(self, t: float) -> float:
        return self.umax * (1.0 - np.exp(-t / self.tau))

    def u(self, z, t):
        """Exact x-velocity at height z, time t."""
        z = np.asarray(z, dtype=float)
        if self.velocity is not None:
            return np.asarray(self.velocity(z, t), dtype=float)
        return self.U(t) * 4.0 * z * (self.H - z) / self.H ** 2

    def shear_rate(self, z, t):
        z = np.asarray(z, dtype=float)
        if self.velocity is not None:   # central difference of the given profile
            d = 1e-6 * self.H
            return np.abs(self.u(z + d, t) - self.u(z - d, t)) / (2 * d)
        return np.abs(self.U(t) * 4.0 * (self.H - 2.0 * z) / self.H ** 2)

    def phase_of(self, z):
        return (np.asarray(z) >= 0.5 * self.H).astype(np.uint8)

    def rho(self, z):
        z = np.asarray(z, dtype=float)
        return np.asarray(self.rho_phase)[self.phase_of(z)] + self.drho * z / self.H

    def eta(self, z, t):
        k = self.phase_of(z)
        g = np.maximum(self.shear_rate(z, t), 1e-12)
        return np.asarray(self.nu_phase)[k] + np.asarray(self.tauy_phase)[k] * (1 - np.exp(-self.hbp_m * g)) / g


def channel_case(name="Channel", dim=2, dp=0.05, H=1.0, L=0.5, W=0.2, rho_phase=(1000.0, 1200.0),
                 nu_phase=(0.1, 0.05), tauy_phase=(0.0, 0.02), hbp_m=10.0, cs0=10.0, gamma=7.0,
                 timemax=1.0, timeout=0.25, nlayers=3) -> tuple[Case, dict]:
    """The resolved case of the synthetic channel and its particle arrays at t = 0 (sorted by idp)."""
    nx, nz = int(round(L / dp)), int(round(H / dp))
    ny = int(round(W / dp)) if dim == 3 else 1
    xs = (np.arange(nx) + 0.5) * dp
    ys = (np.arange(ny) + 0.5) * dp if dim == 3 else np.zeros(1)
    zf = (np.arange(nz) + 0.5) * dp
    zb = np.concatenate([-(np.arange(nlayers) + 0.5) * dp, H + (np.arange(nlayers) + 0.5) * dp])

    def grid(zvals):
        X, Y, Z = np.meshgrid(xs, ys, zvals, indexing="ij")
        return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])

    pb, pf = grid(zb), grid(zf)
    # fluid ordered by phase (phase 0 below H/2), as gencase would produce two blocks
    pf = pf[np.argsort(pf[:, 2] >= 0.5 * H, kind="stable")]
    nb, nf0 = len(pb), int(np.sum(pf[:, 2] < 0.5 * H))
    nf1 = len(pf) - nf0
    fluidcount = 10
    rho0 = rho_phase[0]
    constants = make_constants(dim=dim, dp=dp, gravity=(0.1, 0.0, 0.0), rhop0=rho0, cs0=cs0, gamma=gamma, cfl=0.1,
                               coefh=1.0, h=math.sqrt(dim) * dp, speedsound=cs0)
    blocks = [Block("fixed", 0, fluidcount + 1, 0, nb),
              Block("fluid", 0, 1, nb, nf0),
              Block("fluid", 1, 2, nb + nf0, nf1)]
    phases = [make_phase(mkfluid=k, rhop=rho_phase[k], visco=nu_phase[k], tau_yield=tauy_phase[k],
                         hbp_m=hbp_m if tauy_phase[k] > 0 else 0.0, hbp_n=1.0, csound=cs0, gamma=gamma)
              for k in range(2)]
    params = {"RheologyTreatment": 2, "StepAlgorithm": 2, "TimeMax": timemax, "TimeOut": timeout,
              "XPeriodicIncZ": 0.0}
    if dim == 3:
        params["YPeriodicIncZ"] = 0.0
    case = make_case(constants, name=name, blocks=blocks, phases=phases, parameters=params,
                     domain=((0.0, 0.0, -nlayers * dp), (L, 0.0 if dim == 2 else W, H + nlayers * dp)),
                     fluidcount=fluidcount)
    pos = np.vstack([pb, pf])
    n = len(pos)
    arrays = {
        "idp": np.arange(n, dtype=np.uint32),
        "pos": pos,
        "type": np.concatenate([np.full(nb, TYPE_FIXED), np.full(nf0 + nf1, TYPE_FLUID)]).astype(np.uint8),
        "mk": np.concatenate([np.full(nb, fluidcount + 1), np.full(nf0, 1), np.full(nf1, 2)]).astype(np.uint16),
        "phase": np.concatenate([np.zeros(nb + nf0), np.ones(nf1)]).astype(np.uint8),
    }
    return case, arrays


def make_channel_run(path: str | Path, nparts: int = 5, dim: int = 2, dp: float = 0.05, H: float = 1.0,
                     umax: float = 0.02, tau: float = 0.3, drho: float = 5.0, run_csv: bool = True,
                     excluded: bool = True, velocity: Callable | None = None, **case_kw) -> ChannelRun:
    """Write a synthetic run directory at ``path``; returns a :class:`ChannelRun` with the exact fields.

    ``velocity(z, t)``: an x-velocity profile to write instead of the default growing parabola (the shear rate is
    then its central difference). ``case_kw`` go to :func:`channel_case` (L, rho_phase, nu_phase, tauy_phase ...).
    """
    path = Path(path)
    timeout = case_kw.pop("timeout", 0.25)
    case, base = channel_case(dim=dim, dp=dp, H=H, timeout=timeout, timemax=timeout * max(nparts - 1, 1),
                              **case_kw)
    parts, outs = [], {}
    ph = case.phases
    run = ChannelRun(path=path, case=case, times=[], H=H, umax=umax, tau=tau, drho=drho,
                     rho_phase=tuple(p.rhop for p in ph), nu_phase=tuple(p.visco for p in ph),
                     tauy_phase=tuple(p.tau_yield for p in ph), hbp_m=max(p.hbp_m for p in ph),
                     velocity=velocity)
    z = base["pos"][:, 2]
    fluid = base["type"] == TYPE_FLUID
    rows = []
    dt = 1e-4
    for i in range(nparts):
        t = i * timeout
        vel = np.zeros((len(z), 3))
        vel[fluid, 0] = run.u(z[fluid], t)
        rho = np.full(len(z), case.constants.rhop0)
        rho[fluid] = run.rho(z[fluid])
        rhok = np.asarray(run.rho_phase)[base["phase"]]
        press = ph[0].b * ((rho / rhok) ** case.constants.gamma - 1.0)
        g = np.zeros(len(z))
        g[fluid] = run.shear_rate(z[fluid], t)
        eta = np.zeros(len(z))
        eta[fluid] = run.eta(z[fluid], t)
        arrays = dict(base, vel=vel, rho=rho, press=press, shear_rate=g, eta=eta, yielded=g > 0.1)
        # interval i excludes i particles (the first fluid ids: x = dp/2, from the bottom up)
        nout = i if excluded else 0
        before, total = sum(run.excluded_per_part), sum(run.excluded_per_part) + nout
        fluid_ids = np.nonzero(fluid)[0]
        alive = np.ones(len(z), bool)
        alive[fluid_ids[:total]] = False
        parts.append((t, int(round(t / dt)), dt, {k: v[alive] for k, v in arrays.items()}))
        run.times.append(t)
        if nout:
            idx = fluid_ids[before:total]
            out = {k: v[idx] for k, v in arrays.items()}
            out["reason"] = np.full(nout, 1 + (i % 4), np.uint8)
            outs[i] = out
        run.excluded_per_part.append(nout)
        if i > 0:
            steps = int(round(timeout / dt))
            dtv = dt * (1.0 + 0.1 * np.sin(i))
            rows.append({"time": t, "steps": steps, "dt_min": 0.8 * dtv, "dt_mean": dtv, "dt_max": 1.2 * dtv,
                         "particles": int(alive.sum()), "excluded": nout,
                         "wall_time": 0.5 * i, "particle_steps_per_s": len(z) * steps / 0.5,
                         "eta_max": float(eta.max()), "dt_limit": ("viscous", "force", "cfl")[i % 3]})
    write_run(path, case, parts, outs)
    if run_csv:
        with open(path / "Run.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=RUN_CSV_COLUMNS)
            w.writeheader()
            w.writerows(rows)
    return run


@pytest.fixture
def channel_run(tmp_path) -> ChannelRun:
    """A 2D synthetic channel run directory with 5 parts (t = 0 … 1 s) and a Run.csv."""
    return make_channel_run(tmp_path / "run")
