"""The resolved-case model and its XML form.

gencase writes ``OUT/CASE.xml``: the user's ``<casedef>`` as given plus an ``<execution>`` section holding what the
solver needs, all resolved (constants computed, particle blocks counted, phases completed with their defaults,
parameters typed and checked). nnsolve reads only ``<execution>`` (as DualSPHysics does) and writes the case as run
to ``DIROUT/Run.xml`` (overrides applied) with the same writer. Nothing else parses these files.

Layout of ``<execution>``::

    <constants>   <data2d value/> <data2dposy value/> <gravity x y z/> <cflnumber value/> <gamma value/>
                  <rhop0 value/> <dp value/> <h value/> <b value/> <cs0 value/> <massbound value/>
                  <massfluid value/> (+ the inputs they came from: hswl, speedsystem, coefsound, speedsound,
                  coefh, hdp, lattice, rhopgradient)
    <particles np nb nbf mkboundfirst mkfluidfirst>
                  <fixed|moving|floating|fluid mkbound|mkfluid mk begin count [refmotion]/>
    <motion>      the <motion> of the case, refs renumbered to moving-block indices
    <floatings>   as given
    <special>     <nnphases> with every phase value explicit (defaults filled in)
    <parameters>  <parameter key value/> as given (typed and validated)
    <simulationdomain> <posmin x y z/> <posmax x y z/> resolved to numbers
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from lxml import etree

from .errors import CaseError
from .fileio import write_bytes_atomic
from . import parameters as P

BLOCK_KINDS = ("fixed", "moving", "floating", "fluid")


@dataclass
class Constants:
    """Resolved physical and numerical constants (SI). ``b`` is the Tait stiffness B = cs0²ρ0/γ [Pa]."""

    dim: int
    data2dposy: float
    gravity: tuple[float, float, float]
    cflnumber: float
    gamma: float
    rhop0: float
    dp: float
    h: float
    b: float
    cs0: float
    massbound: float
    massfluid: float
    # inputs, kept for the record
    hswl: float = 0.0
    speedsystem: float = 0.0
    coefsound: float = 20.0
    speedsound: float = 0.0
    coefh: float | None = None
    hdp: float | None = None
    lattice_bound: int = 1
    lattice_fluid: int = 1
    rhopgradient: int = 2


@dataclass
class Phase:
    """One ``<nnphases><phase>``: kinematic ``visco`` [m²/s], specific ``tau_yield``/``tau_max`` [m²/s²]."""

    mkfluid: int
    rhop: float
    visco: float
    tau_yield: float = 0.0
    hbp_m: float = 0.0
    hbp_n: float = 1.0
    csound: float = 0.0      # resolved: the case cs0 when the file gives none
    gamma: float = 0.0       # resolved: the case gamma when the file gives none (or 0)
    tau_max: float = 0.0
    bi_multi: float = 0.0
    phasetype: int = 0
    cohesion: float = 0.0    # read, unused (as in DualSPHysics v5.0)
    phi: float = 0.0         # read, unused

    @property
    def b(self) -> float:
        """Tait stiffness of the phase B_k = c_k²ρ_k/γ_k [Pa]."""
        return self.csound ** 2 * self.rhop / self.gamma

    def as_dict(self) -> dict:
        d = asdict(self)
        d["b"] = self.b
        return d


@dataclass
class Block:
    """A run of consecutive particle ids of one type and mk."""

    kind: str           # fixed | moving | floating | fluid
    mkrel: int          # mkbound or mkfluid as written in the case
    mk: int             # absolute mk
    begin: int
    count: int
    refmotion: int | None = None

    @property
    def end(self) -> int:
        return self.begin + self.count


@dataclass
class Case:
    """A resolved case: everything the solver needs besides the particle arrays."""

    name: str
    constants: Constants
    blocks: list[Block]
    phases: list[Phase]
    parameters: dict = field(default_factory=dict)   # typed values, only the keys given
    domain_min: tuple[float, float, float] = (0.0, 0.0, 0.0)
    domain_max: tuple[float, float, float] = (0.0, 0.0, 0.0)
    boundcount: int = 240
    fluidcount: int = 10
    motion_xml: str | None = None     # serialised <motion>, refs = moving-block indices
    floatings_xml: str | None = None
    casedef_xml: str | None = None    # the user's <casedef>, verbatim (normalised)
    modules_xml: str | None = None    # <modules> holding the <special> sections of other physics modules, as given
    source: str | None = None         # where it was read from (for error messages)

    # -- derived -------------------------------------------------------------------------------------------------
    @property
    def np(self) -> int:
        return sum(b.count for b in self.blocks)

    def count(self, kind: str) -> int:
        return sum(b.count for b in self.blocks if b.kind == kind)

    def param(self, key: str):
        """Parameter value, or its default from :data:`nnsph.parameters.PARAMETERS`."""
        return P.value(self.parameters, key)

    @property
    def periodic(self) -> dict[str, tuple[float, float, float]]:
        return P.periodic_axes(self.parameters)

    def phase_index(self, mkfluid: int) -> int:
        for i, ph in enumerate(self.phases):
            if ph.mkfluid == mkfluid:
                return i
        raise KeyError(mkfluid)

    def meta(self) -> dict:
        """The case part of a snapshot's ``meta``."""
        c = self.constants
        return {"case": self.name, "dp": c.dp, "h": c.h, "dim": c.dim, "data2dposy": c.data2dposy,
                "phases": [p.as_dict() for p in self.phases],
                "blocks": [asdict(b) for b in self.blocks]}

    # -- XML -----------------------------------------------------------------------------------------------------
    def to_xml(self) -> bytes:
        root = etree.Element("case", name=self.name)
        if self.casedef_xml:
            root.append(etree.fromstring(self.casedef_xml))
        ex = etree.SubElement(root, "execution")
        ct = etree.SubElement(ex, "constants")
        c = self.constants
        for key in ("data2d", "data2dposy", "gravity", "cflnumber", "gamma", "rhop0", "dp", "h", "b", "cs0",
                    "massbound", "massfluid", "hswl", "speedsystem", "coefsound", "speedsound", "coefh", "hdp",
                    "lattice", "rhopgradient"):
            if key == "data2d":
                etree.SubElement(ct, key, value="true" if c.dim == 2 else "false")
            elif key == "gravity":
                etree.SubElement(ct, key, x=_f(c.gravity[0]), y=_f(c.gravity[1]), z=_f(c.gravity[2]))
            elif key == "lattice":
                etree.SubElement(ct, key, bound=str(c.lattice_bound), fluid=str(c.lattice_fluid))
            else:
                v = getattr(c, key)
                if v is not None:
                    etree.SubElement(ct, key, value=_f(v))
        nb = self.np - self.count("fluid")
        fluid_mks = [b.mk for b in self.blocks if b.kind == "fluid"]
        parts = etree.SubElement(ex, "particles", np=str(self.np), nb=str(nb), nbf=str(self.count("fixed")),
                                 mkboundfirst=str(self.fluidcount + 1), mkfluidfirst="1",
                                 boundcount=str(self.boundcount), fluidcount=str(self.fluidcount))
        del fluid_mks
        for b in self.blocks:
            attrs = {"mkfluid" if b.kind == "fluid" else "mkbound": str(b.mkrel), "mk": str(b.mk),
                     "begin": str(b.begin), "count": str(b.count)}
            if b.refmotion is not None:
                attrs["refmotion"] = str(b.refmotion)
            etree.SubElement(parts, b.kind, **attrs)
        if self.motion_xml:
            ex.append(etree.fromstring(self.motion_xml))
        if self.floatings_xml:
            ex.append(etree.fromstring(self.floatings_xml))
        sp = etree.SubElement(ex, "special")
        if self.modules_xml:
            for sec in etree.fromstring(self.modules_xml):
                sp.append(sec)
        if self.phases:
            nn = etree.SubElement(sp, "nnphases")
            for ph in self.phases:
                pe = etree.SubElement(nn, "phase", mkfluid=str(ph.mkfluid))
                for tag, attr in _PHASE_TAGS.items():
                    etree.SubElement(pe, tag, value=_f(getattr(ph, attr)))
        pe = etree.SubElement(ex, "parameters")
        for key, val in self.parameters.items():
            etree.SubElement(pe, "parameter", key=key, value=_f(val) if isinstance(val, (int, float)) else str(val))
        sd = etree.SubElement(ex, "simulationdomain")
        etree.SubElement(sd, "posmin", **dict(zip("xyz", map(_f, self.domain_min))))
        etree.SubElement(sd, "posmax", **dict(zip("xyz", map(_f, self.domain_max))))
        return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")

    def write(self, path: str | Path) -> None:
        """Write the resolved case XML atomically."""
        write_bytes_atomic(path, self.to_xml())

    def with_parameters(self, **overrides) -> "Case":
        """A copy with some parameters replaced (values converted and checked like the XML's)."""
        new = copy.deepcopy(self)
        for key, val in overrides.items():
            new.parameters[key] = P.convert(key, str(val)) if isinstance(val, str) else val
        return new


_PHASE_TAGS = {"rhop": "rhop", "csound": "csound", "gamma": "gamma", "visco": "visco", "tau_yield": "tau_yield",
               "tau_max": "tau_max", "Bi_multi": "bi_multi", "HBP_m": "hbp_m", "HBP_n": "hbp_n",
               "phasetype": "phasetype", "cohesion": "cohesion", "phi": "phi"}


def _f(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))  # np.float64 is a float whose repr is "np.float64(..)"
    return str(v)


# -- reading ---------------------------------------------------------------------------------------------------

def load_case(path: str | Path) -> Case:
    """Read a resolved case (``CASE.xml`` or ``Run.xml``). Errors name the file, line and element."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise CaseError("no such resolved case file (run gencase first)", src)
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False)
    try:
        root = etree.parse(str(path), parser).getroot()
    except etree.XMLSyntaxError as exc:
        raise CaseError(f"malformed XML: {exc.msg}", src, exc.lineno) from None
    ex = root.find("execution")
    if ex is None or ex.find("particles") is None or ex.find("constants") is None:
        raise CaseError("not a resolved case: no <execution> with <constants> and <particles> "
                        "(is this a _Def.xml? run gencase on it first)", src, root.sourceline, root.tag)

    def num(el, attr="value", kind=float):
        raw = el.get(attr)
        try:
            v = kind(raw)
        except (TypeError, ValueError, OverflowError):
            raise CaseError(f"attribute {attr}='{raw}' is not a number", src, el.sourceline, el.tag) from None
        if kind is float and not math.isfinite(v):
            raise CaseError(f"attribute {attr}='{raw}' is not a finite number", src, el.sourceline, el.tag)
        return v

    ct = ex.find("constants")
    vals: dict = {}
    for el in ct:
        if not isinstance(el.tag, str):
            continue
        if el.tag == "data2d":
            vals["dim"] = 2 if el.get("value", "false").lower() == "true" else 3
        elif el.tag == "gravity":
            vals["gravity"] = tuple(num(el, a) for a in "xyz")
        elif el.tag == "lattice":
            vals["lattice_bound"] = num(el, "bound", int)
            vals["lattice_fluid"] = num(el, "fluid", int)
        elif el.tag == "rhopgradient":
            vals["rhopgradient"] = int(num(el))
        else:
            vals[el.tag] = num(el)
    try:
        constants = Constants(**vals)
    except TypeError as exc:
        raise CaseError(f"incomplete constants: {exc}", src, ct.sourceline, "constants") from None

    pe = ex.find("particles")
    blocks = []
    for el in pe:
        if not isinstance(el.tag, str):
            continue
        if el.tag not in BLOCK_KINDS:
            raise CaseError(f"unknown particle block '{el.tag}'", src, el.sourceline, el.tag)
        rel = el.get("mkfluid" if el.tag == "fluid" else "mkbound")
        ref = el.get("refmotion")
        blocks.append(Block(el.tag, int(rel), num(el, "mk", int), num(el, "begin", int), num(el, "count", int),
                            int(ref) if ref is not None else None))
    phases = []
    nn = ex.find("special/nnphases")
    if nn is not None:
        for ph in nn.findall("phase"):
            kw = {"mkfluid": num(ph, "mkfluid", int)}
            for tag, attr in _PHASE_TAGS.items():
                e = ph.find(tag)
                if e is not None:
                    kw[attr] = num(e, kind=int if attr == "phasetype" else float)
            phases.append(Phase(**kw))
    params = {}
    for el in ex.findall("parameters/parameter"):
        params[el.get("key")] = P.convert(el.get("key"), el.get("value"), src, el.sourceline)
    dmin = dmax = (0.0, 0.0, 0.0)
    sd = ex.find("simulationdomain")
    if sd is not None:
        dmin = tuple(num(sd.find("posmin"), a) for a in "xyz")
        dmax = tuple(num(sd.find("posmax"), a) for a in "xyz")
    motion = ex.find("motion")
    floatings = ex.find("floatings")
    casedef = root.find("casedef")
    modules = None
    sp = ex.find("special")
    if sp is not None and any(isinstance(c.tag, str) and c.tag != "nnphases" for c in sp):
        modules = etree.Element("modules")
        for c in sp:
            if isinstance(c.tag, str) and c.tag != "nnphases":
                c.set("line", str(c.sourceline))          # where it is in this file (nnsolve's refusal names it)
                modules.append(copy.deepcopy(c))
    return Case(name=root.get("name") or path.stem, constants=constants, blocks=blocks, phases=phases,
                parameters=params, domain_min=dmin, domain_max=dmax,
                boundcount=int(pe.get("boundcount", 240)), fluidcount=int(pe.get("fluidcount", 10)),
                motion_xml=etree.tostring(motion).decode() if motion is not None else None,
                floatings_xml=etree.tostring(floatings).decode() if floatings is not None else None,
                casedef_xml=etree.tostring(casedef).decode() if casedef is not None else None,
                modules_xml=etree.tostring(modules).decode() if modules is not None else None,
                source=src)
