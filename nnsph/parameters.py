"""The ``<parameters>`` keys of a DualSPHysics case: one table used by gencase (validation) and nnsolve (values).

Each key has a type, a default (``None`` = no default / optional), a description, and a status:

- ``used``: nnsph acts on it;
- ``ignored``: DualSPHysics reads it but it has no effect in the non-Newtonian solver (or in nnsph); accepted
  with a warning saying so;
- ``deprecated``: an old DualSPHysics spelling, accepted with a warning.

Keys outside this table are an error ("did you mean ...").
Sources: DualSPHysics ``_FmtXML__Parameters.xml`` and ``JSph::LoadConfigParameters`` (docs/references.md §D1.8).
Additional nnsph-only keys are marked ``nnsph``.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import CaseError, closest


@dataclass(frozen=True)
class Param:
    key: str
    type: type
    default: object
    doc: str
    status: str = "used"  # used | ignored | deprecated | nnsph


_P = Param
PARAMETERS: dict[str, Param] = {p.key: p for p in [
    _P("SavePosDouble", int, 0, "save positions in double precision (nnsph always does)", "ignored"),
    _P("PosDouble", int, 0, "deprecated name of SavePosDouble", "deprecated"),
    _P("Boundary", int, 1, "boundary method 1:DBC, 2:mDBC"),
    _P("SlipMode", int, 1, "mDBC slip mode 1:vel=0, 2:no-slip, 3:free-slip"),
    _P("NoPenetration", int, 0, "mDBC no-penetration (v5.4)", "ignored"),
    _P("MDBCCorrector", int, 0, "mDBC in the Symplectic corrector"),
    _P("MDBCFastSingle", int, 1, "mDBC single-precision fast path", "ignored"),
    _P("StepAlgorithm", int, 1, "time integrator 1:Verlet, 2:Symplectic"),
    _P("VerletSteps", int, 40, "Verlet: an Euler step every N steps"),
    _P("Kernel", int, 2, "kernel 1:cubic spline, 2:Wendland C2"),
    _P("ViscoTreatment", int, 1, "viscous operator 1:artificial, 2:laminar (Morris), 3:SPH stress divergence"),
    _P("Visco", float, None, "artificial viscosity alpha (ViscoTreatment 1) or kinematic viscosity [m^2/s] of a "
                             "single-phase laminar run"),
    _P("ViscoBoundFactor", float, 1.0, "multiplier of Visco for fluid-boundary pairs"),
    _P("ViscoTime", str, None, "file with visco(t) (single-phase DualSPHysics)", "ignored"),
    _P("DensityDT", int, 0, "density diffusion 0:none, 1:Molteni-Colagrossi, 2:Fourtakas inner, 3:Fourtakas full"),
    _P("DensityDTvalue", float, 0.1, "density diffusion coefficient delta"),
    _P("DeltaSPH", float, 0.0, "deprecated: value > 0 means DensityDT=1 with that delta", "deprecated"),
    _P("Shifting", int, 0, "shifting 0:none, 1:ignore boundaries, 2:ignore fixed, 3:full"),
    _P("ShiftCoef", float, -2.0, "shifting coefficient (0 disables)"),
    _P("ShiftTFS", float, 0.0, "free-surface threshold of shifting (1.5 in 2D, 2.75 in 3D; 0 disables)"),
    _P("ShiftAdvCoef", float, -0.01, "advanced shifting (v5.4)", "ignored"),
    _P("ShiftAdvALE", int, 0, "advanced shifting ALE (v5.4)", "ignored"),
    _P("ShiftAdvNCPress", int, 0, "advanced shifting non-conservative pressure (v5.4)", "ignored"),
    _P("RigidAlgorithm", int, 1, "floating bodies 0:collision-free, 1:SPH, 2:DEM, 3:Chrono", "ignored"),
    _P("FtPause", float, 0.0, "time to freeze floating bodies at the start [s]"),
    _P("FtIgnoreRadius", int, 0, "ignore floating radius with periodic conditions", "ignored"),
    _P("CoefDtMin", float, 0.05, "DtMin = CoefDtMin*h/Cs0"),
    _P("DtIni", float, 0.0, "initial time step [s] (0: h/Cs0)"),
    _P("DtMin", float, 0.0, "minimum time step [s] (0: CoefDtMin*h/Cs0)"),
    _P("DtFixed", float, 0.0, "fixed time step [s] (0: variable)"),
    _P("DtFixedFile", str, "NONE", "file of time [s] / dt [ms] pairs, linearly interpolated (NONE: off)"),
    _P("DtAllParticles", int, 0, "1: the velocity limit of dt uses all particles, not only fluid/floating"),
    _P("TimeMax", float, None, "simulated time [s]"),
    _P("TimeOut", float, None, "output period [s]"),
    _P("TimeOutExtra", float, 0.001, "output period of motion/floating extras [s]", "ignored"),
    _P("RhopOutMin", float, 700.0, "fluid particles with a lower density are excluded [kg/m^3]"),
    _P("RhopOutMax", float, 1300.0, "fluid particles with a higher density are excluded [kg/m^3]"),
    _P("WrnPartsOut", int, 1, "warn when 1, 2, 5, 10, 20 ... % of the fluid particles are excluded"),
    _P("MinFluidStop", float, 0.0, "stop when the fluid falls below this fraction of its initial count"),
    _P("PartsOutMax", float, 1.0, "stop when more than this fraction of fluid particles is excluded"),
    _P("XPeriodicIncY", float, None, "periodic in x; y shift of the image"),
    _P("XPeriodicIncZ", float, None, "periodic in x; z shift of the image"),
    _P("YPeriodicIncX", float, None, "periodic in y; x shift of the image"),
    _P("YPeriodicIncZ", float, None, "periodic in y; z shift of the image"),
    _P("ZPeriodicIncX", float, None, "periodic in z; x shift of the image"),
    _P("ZPeriodicIncY", float, None, "periodic in z; y shift of the image"),
    _P("XYPeriodic", float, None, "periodic in x and y"),
    _P("XZPeriodic", float, None, "periodic in x and z"),
    _P("YZPeriodic", float, None, "periodic in y and z"),
    _P("Symmetry", int, 0, "y=0 mirror symmetry", "ignored"),
    _P("IncZ", float, 0.0, "deprecated: extend the domain in z+ by this fraction", "deprecated"),
    _P("DomainFixed", str, None, "deprecated: fixed domain xmin:ymin:zmin:xmax:ymax:zmax", "deprecated"),
    *[_P(f"DomainFixed{a}{b}", float, None, f"deprecated: fixed domain {a}{b}", "deprecated")
      for a in "XYZ" for b in ("min", "max")],
    _P("RheologyTreatment", int, 1, "1: single-phase Newtonian, 2: non-Newtonian multiphase (<nnphases>)"),
    _P("VelocityGradientType", int, 1, "velocity gradient 1:FDA (per pair), 2:SPH (per particle)"),
    _P("RelaxationDt", float, 0.2, "viscous time-step factor: dt_visc = h^2/(eta_max*RelaxationDt)"),
    # nnsph additions
    _P("ViscousIntegration", str, "explicit", "viscous step: explicit | implicit (semi-implicit CG)", "nnsph"),
    _P("ViscousTol", float, 1e-4, "implicit viscous step: CG stops at |r| <= tol*|r0| (relative to the step's viscous increment)", "nnsph"),
    _P("ViscousMaxIter", int, 1000, "implicit viscous step: at most this many CG iterations per solve", "nnsph"),
    _P("ViscousPicard", int, 1, "implicit viscous step: solves per step, eta re-evaluated from the new velocity before each further one", "nnsph"),
    _P("ViscousAveraging", str, "harmonic", "pair viscosity of the laminar and stress operators: harmonic | arithmetic | geometric mean of the dynamic viscosities mu = rho*eta (GPUSPH's viscous averaging)", "nnsph"),
    _P("ViscoCap", float, 0.0, "cap of the apparent kinematic viscosity [m^2/s] (0: default of nnsph.rheology.default_eta_cap: K + m*tau_y for n <= 1, none for n > 1 or bi-viscosity)", "nnsph"),
]}

PERIODIC_KEYS = ("XPeriodicIncY", "XPeriodicIncZ", "YPeriodicIncX", "YPeriodicIncZ", "ZPeriodicIncX",
                 "ZPeriodicIncY", "XYPeriodic", "XZPeriodic", "YZPeriodic")


def convert(key: str, raw: str, file: str | None = None, line: int | None = None):
    """The typed value of ``<parameter key=.. value=raw>``; :class:`CaseError` for an unknown key or bad value."""
    p = PARAMETERS.get(key)
    if p is None:
        raise CaseError(f"unknown parameter key '{key}'{closest(key, PARAMETERS)}", file, line, "parameter")
    try:
        if p.type is int:
            f = float(raw)
            if f != int(f):
                raise ValueError
            return int(f)
        if p.type is float:
            return float(raw)
        return str(raw)
    except (TypeError, ValueError):
        raise CaseError(f"parameter '{key}': value '{raw}' is not {p.type.__name__}", file, line,
                        "parameter") from None


def periodic_axes(params: dict) -> dict[str, tuple[float, float, float]]:
    """Periodic axes switched on by the *presence* of a key (as in DualSPHysics), with the image increment.

    Returns ``{'x': (incx, incy, incz), ...}`` where the periodic axis' own component is 0 (the solver fills in
    −L) and the other components are the user's shifts.
    """
    out: dict[str, list[float]] = {}

    def axis(a):
        return out.setdefault(a, [0.0, 0.0, 0.0])

    for key in PERIODIC_KEYS:
        if key not in params:
            continue
        v = float(params[key] or 0.0)
        if key.endswith("Periodic"):
            for a in key[:2].lower():
                axis(a)
        else:
            a, other = key[0].lower(), key[-1].lower()
            axis(a)["xyz".index(other)] = v
    return {a: tuple(v) for a, v in out.items()}


def value(params: dict, key: str):
    """The value of ``key`` in a (typed) parameter dictionary, or the table default."""
    if key in params:
        return params[key]
    return PARAMETERS[key].default
