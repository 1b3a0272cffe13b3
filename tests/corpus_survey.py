"""Run gencase over a tree of DualSPHysics ``*_Def.xml`` files, each from its own folder, and tabulate the outcome.

    python tests/corpus_survey.py ROOT [--dpmul F] [--solve]

Prints one line per case: ``ok N`` (particles), or the first error. ``--dpmul`` multiplies each case's dp (coarse
and fast). Used by tests/test_gencase_corpus.py.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path


def case_files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*_Def.xml"))


def run_one(path: Path, dpmul: float = 1.0, outdir: Path | None = None):
    """(status, detail, warnings, seconds): status 'ok' (detail = particle count) or 'error' (detail = message)."""
    from gencase.casedef import generate, write_outputs
    from nnsph.errors import NnsphError

    warns: list[str] = []
    t0 = time.perf_counter()
    cwd = os.getcwd()
    os.chdir(path.parent)
    try:
        gen = generate(path.name, dp_factor=dpmul, warn=warns.append)
        if outdir is not None:
            write_outputs(gen, outdir / gen.case.name)
        return "ok", gen.case.np, warns, time.perf_counter() - t0
    except NnsphError as exc:
        return "error", str(exc), warns, time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - the survey reports tracebacks as defects
        return "crash", f"{type(exc).__name__}: {exc}", warns, time.perf_counter() - t0
    finally:
        os.chdir(cwd)


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--dpmul", type=float, default=1.0)
    ap.add_argument("--only", default="")
    ap.add_argument("--warn", action="store_true")
    args = ap.parse_args(argv)
    root = Path(args.root).resolve()
    n_ok = 0
    files = [p for p in case_files(root) if args.only in str(p)]
    for p in files:
        st, detail, warns, sec = run_one(p, args.dpmul)
        n_ok += st == "ok"
        print(f"{st:5} {sec:6.1f}s {str(p.relative_to(root)):70} {detail}", flush=True)
        if args.warn:
            for w in warns:
                print("        W", w)
    print(f"{n_ok} of {len(files)} generate")


if __name__ == "__main__":
    sys.exit(main())
