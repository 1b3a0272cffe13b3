"""``gencase``: a DualSPHysics ``_Def.xml`` case → ``OUT/CASE.xml`` (resolved case) + ``OUT/CASE.npz`` (t = 0).

Thin: parses the options, calls :func:`gencase.casedef.generate` and :func:`~gencase.casedef.write_outputs`, prints
the summary, and maps :class:`nnsph.errors.NnsphError` (and I/O failures) to one line on stderr and exit code 2.
Nothing is written to OUT before the whole case has been generated.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import click

from nnsph.errors import NnsphError
from nnsph.fileio import os_error_line


def _case_path(arg: str) -> Path:
    """``CASE_Def`` or ``CASE_Def.xml`` (the extension is optional, as in DualSPHysics)."""
    p = Path(arg)
    if not p.exists() and p.suffix.lower() != ".xml" and p.with_name(p.name + ".xml").exists():
        return p.with_name(p.name + ".xml")
    return p


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="nnsph", prog_name="gencase")
@click.argument("case_def", metavar="CASE_Def[.xml]")
@click.argument("out", metavar="OUT/CASE")
@click.option("--vtk", is_flag=True, help="also write the previews OUT/CASE_All.vtp, CASE_Bound.vtp, "
                                          "CASE_Fluid.vtp and the <shapeout> VTK files")
@click.option("--dp", type=float, default=None, metavar="DP",
              help="override <definition dp> [m] (DualSPHysics GenCase -dp:)")
@click.option("--quiet", "-q", is_flag=True, help="no summary (warnings and errors still go to stderr)")
def main(case_def, out, vtk, dp, quiet):
    """Generate the particles of a DualSPHysics case.

    Reads CASE_Def[.xml] and writes OUT/CASE.xml (the resolved case: constants, particle blocks, phases,
    parameters, domain) and OUT/CASE.npz (the initial state, the snapshot format of every Part file).

    \b
    Example:
      gencase cases/CasePoiseuilleNN/CasePoiseuilleNN_Def out/CasePoiseuilleNN/CasePoiseuilleNN --vtk
    """
    from .casedef import generate, summary, write_outputs

    outbase = Path(out)
    if outbase.suffix.lower() == ".xml":
        outbase = outbase.with_suffix("")

    def warn(line: str) -> None:
        click.echo(f"gencase: warning: {line}", err=True)

    try:
        with tempfile.TemporaryDirectory(prefix="gencase-shapes-") as stage:
            gen = generate(_case_path(case_def), name=outbase.name, dp=dp, shapes_dir=stage if vtk else None,
                           warn=warn)
            written = write_outputs(gen, outbase, vtk=vtk)
    except NnsphError as exc:
        click.echo(f"gencase: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except OSError as exc:            # disk full, read-only OUT, a file where a directory should be ...
        click.echo(f"gencase: error: {os_error_line(exc)}", err=True)
        sys.exit(2)
    except MemoryError:
        click.echo("gencase: error: out of memory (a coarser dp or a smaller <definition> box)", err=True)
        sys.exit(2)
    if not quiet:
        click.echo(summary(gen, outbase))
        if vtk:
            click.echo("  previews: " + ", ".join(p.name for p in written[2:]))
