"""Memory budget: refuse a case that cannot fit *before* allocating it.

A Python process that asks for more memory than the machine has either dies with a ``MemoryError`` after a long
allocation, or is killed by the kernel's out-of-memory killer with no message at all. gencase and nnsolve therefore
estimate what a case needs from its particle / lattice-node / cell counts and stop with one line (the counts, the
bytes needed, the bytes available) when it is more than the memory the system reports as available.

The per-item figures are measured upper bounds (peak resident memory of gencase on CasePoiseuille between dp = 2 mm
and 1 mm: 108 bytes per lattice node; ``Simulation.nbytes()`` of nnsolve: 192 bytes of particle arrays per slot,
37 bytes of per-thread force buffers), rounded up.
"""

from __future__ import annotations

import os

#: gencase: bytes per node of the <definition> lattice (drawing state + the particle arrays written)
GENCASE_BYTES_PER_NODE = 120
#: nnsolve: bytes per particle (state arrays, room for periodic images) and per particle and thread (buffers)
SOLVER_BYTES_PER_PARTICLE = 300
SOLVER_BYTES_PER_PARTICLE_THREAD = 40
#: nnsolve: bytes per cell of the neighbour grid (cell begin / pointer arrays, int32)
SOLVER_BYTES_PER_CELL = 8


def available() -> int | None:
    """Bytes the system reports as available (``MemAvailable`` of /proc/meminfo, else the physical memory)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def fmt_bytes(n: float) -> str:
    """``1.65 TiB``, ``312 MiB``."""
    for unit, scale in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def shortfall(nbytes: float, what: str) -> str | None:
    """The refusal line when ``nbytes`` exceed the available memory (None when it fits or nothing is known).

    ``what`` names the counts, e.g. ``"2.4e+08 particles"``."""
    avail = available()
    if avail is None or not nbytes > avail:
        return None
    return f"{what} would need about {fmt_bytes(nbytes)} of memory; {fmt_bytes(avail)} is available"
