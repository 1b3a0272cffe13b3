"""Reference data shipped with the package (``postprocess/data/*.csv``, declared as package data in
``pyproject.toml``) and the one reader of the validation CSV format.

The files production code reads (the benchmarks of :mod:`postprocess.benchmarks`):

- ``lapillonne_poiseuille_centreline_history.csv``: the start-up centre-line velocity u_c(t) of the Lapillonne et al.
  (2025, GMD 18:7059) Poiseuille benchmark (:mod:`postprocess.benchmarks.lapillonne`);
- ``dambreak_koshizuka_oka_1996.csv``: the dam-break front positions of Koshizuka & Oka (1996)
  (:mod:`postprocess.benchmarks.dambreak`);
- ``lock_exchange_front_speeds_rho1200_1000.csv``: the light-front speed of the lock exchange
  (:mod:`postprocess.benchmarks.lock_exchange`).

Each file says in its ``#`` comment lines where its numbers come from. Test-only data stays in ``tests/data``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from nnsph.errors import NnsphError


def reference_path(name: str) -> Path:
    """The path of the packaged reference file ``name`` (``postprocess/data/<name>``), read through
    :mod:`importlib.resources` so that an installed package finds its own copy."""
    return Path(str(resources.files("postprocess") / "data" / name))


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
