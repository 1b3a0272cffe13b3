"""``nnsolve``: run the SPH solver on a case prepared by gencase.

    nnsolve OUT/CASE [DIROUT] [options]

reads ``OUT/CASE.xml`` + ``OUT/CASE.npz`` and writes the run into DIROUT (default: the directory of OUT/CASE).
Options mirror DualSPHysics' and override the case's ``<parameters>``; see ``docs/solver.md``.
"""

from __future__ import annotations

import os
import sys

import click

from nnsph.errors import NnsphError
from nnsph.parameters import PARAMETERS

_DDT = {"none": 0, "0": 0, "1": 1, "2": 2, "3": 3}
_SHIFT = {"none": 0, "0": 0, "nobound": 1, "1": 1, "nofixed": 2, "2": 2, "full": 3, "3": 3}


def _kv(values) -> dict:
    """``--set KEY=VALUE`` pairs → {key: value string}; unknown keys fail with a "did you mean"."""
    from nnsph.errors import closest
    out = {}
    for item in values:
        if "=" not in item:
            _fail(f"--set '{item}': expected KEY=VALUE")
        key, val = item.split("=", 1)
        if key not in PARAMETERS:
            _fail(f"--set: unknown parameter key '{key}'{closest(key, PARAMETERS)}")
        out[key] = val
    return out


@click.command(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.argument("case", required=False)
@click.argument("dirout", required=False)
@click.option("--tmax", type=float, help="simulated time [s] (TimeMax)")
@click.option("--tout", type=float, help="time between snapshots [s] (TimeOut)")
@click.option("--threads", type=int, help="number of threads (default: all cores)")
@click.option("--symplectic", "algo", flag_value=2, help="Symplectic time integration (StepAlgorithm=2)")
@click.option("--verlet", "algo", flag_value=1, help="Verlet time integration (StepAlgorithm=1)")
@click.option("--verlet-steps", type=int, help="Verlet: an Euler step every N steps (VerletSteps)")
@click.option("--wendland", "kernel", flag_value=2, help="Wendland C2 kernel (Kernel=2)")
@click.option("--cubic", "kernel", flag_value=1, help="cubic spline kernel (Kernel=1)")
@click.option("--visco-art", type=float, help="artificial viscosity alpha (ViscoTreatment=1, Visco)")
@click.option("--visco-lam", type=float, help="laminar viscosity: Morris operator (ViscoTreatment=2); for a "
                                              "single-phase case also the kinematic viscosity [m^2/s] (Visco)")
@click.option("--visco-bound-factor", type=float, help="viscosity multiplier for fluid-boundary pairs")
@click.option("--ddt", type=click.Choice(list(_DDT)), help="density diffusion: none, 1 Molteni, 2 Fourtakas "
                                                           "(inner), 3 Fourtakas (full)")
@click.option("--ddt-value", type=float, help="density diffusion coefficient delta (DensityDTvalue)")
@click.option("--shifting", type=click.Choice(list(_SHIFT)), help="shifting: none, nobound, nofixed, full")
@click.option("--shift-coef", type=float, help="shifting coefficient (ShiftCoef)")
@click.option("--shift-tfs", type=float, help="free-surface threshold of shifting (ShiftTFS)")
@click.option("--viscous", "viscous", type=click.Choice(["explicit", "implicit"]),
              help="viscous step: explicit, or implicit (backward Euler for the Morris operator, CG; "
                   "ViscousIntegration)")
@click.option("--viscous-averaging", type=click.Choice(["harmonic", "arithmetic", "geometric"]),
              help="mean of the two dynamic viscosities in a laminar/stress pair (ViscousAveraging)")
@click.option("--dt-fixed", type=float, help="fixed time step [s] (DtFixed)")
@click.option("--dt-ini", type=float, help="first time step [s] (DtIni)")
@click.option("--dt-min", type=float, help="minimum time step [s] (DtMin)")
@click.option("--rhopout", metavar="MIN:MAX", help="fluid density window [kg/m^3] (RhopOutMin, RhopOutMax)")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="override any <parameter> (repeatable), e.g. --set RelaxationDt=0.5")
@click.option("--resume", is_flag=True, help="continue the run in DIROUT (or CASE's directory) from its last "
                                             "complete snapshot")
@click.option("--nsteps", type=int, help="stop after this many steps (debugging, benchmarks)")
@click.option("--quiet", "-q", is_flag=True, help="no progress output on the terminal")
def main(case, dirout, tmax, tout, threads, algo, verlet_steps, kernel, visco_art, visco_lam, visco_bound_factor,
         ddt, ddt_value, shifting, shift_coef, shift_tfs, viscous, viscous_averaging, dt_fixed, dt_ini, dt_min, rhopout,
         sets, resume, nsteps, quiet):
    """Run the SPH solver on CASE (OUT/CASE from gencase: OUT/CASE.xml + OUT/CASE.npz), writing DIROUT.

    With --resume, CASE may be omitted when DIROUT is given (nnsolve --resume DIROUT), or CASE alone names
    the run directory's case (its directory is DIROUT).
    """
    from solver.run import RunRequest, run

    ov: dict = {}
    if tmax is not None:
        ov["TimeMax"] = tmax
    if tout is not None:
        ov["TimeOut"] = tout
    if algo is not None:
        ov["StepAlgorithm"] = algo
    if verlet_steps is not None:
        ov["VerletSteps"] = verlet_steps
    if kernel is not None:
        ov["Kernel"] = kernel
    if visco_art is not None and visco_lam is not None:
        _fail("--visco-art and --visco-lam exclude each other")
    if visco_art is not None:
        ov.update(ViscoTreatment=1, Visco=visco_art)
    if visco_lam is not None:
        ov.update(ViscoTreatment=2, Visco=visco_lam)
    if visco_bound_factor is not None:
        ov["ViscoBoundFactor"] = visco_bound_factor
    if ddt is not None:
        ov["DensityDT"] = _DDT[ddt]
    if ddt_value is not None:
        ov["DensityDTvalue"] = ddt_value
    if shifting is not None:
        ov["Shifting"] = _SHIFT[shifting]
    if shift_coef is not None:
        ov["ShiftCoef"] = shift_coef
    if shift_tfs is not None:
        ov["ShiftTFS"] = shift_tfs
    if viscous is not None:
        ov["ViscousIntegration"] = viscous
    if viscous_averaging is not None:
        ov["ViscousAveraging"] = viscous_averaging
    if dt_fixed is not None:
        ov["DtFixed"] = dt_fixed
    if dt_ini is not None:
        ov["DtIni"] = dt_ini
    if dt_min is not None:
        ov["DtMin"] = dt_min
    if rhopout is not None:
        try:
            lo, hi = (float(v) for v in rhopout.split(":"))
        except ValueError:
            _fail(f"--rhopout '{rhopout}': expected MIN:MAX")
        ov.update(RhopOutMin=lo, RhopOutMax=hi)
    ov.update(_kv(sets))
    if resume and case and not dirout and os.path.isdir(case):
        case, dirout = None, case
    try:
        run(RunRequest(case=case, dirout=dirout, overrides=ov, resume=resume, quiet=quiet, threads=threads,
                       nsteps=nsteps))
    except NnsphError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        click.echo("nnsolve: aborted", err=True)
        sys.exit(130)


def _fail(msg: str):
    click.echo(f"nnsolve: error: {msg}", err=True)
    sys.exit(2)


if __name__ == "__main__":
    main()
