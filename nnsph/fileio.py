"""Atomic file writes: write to a temporary file in the target directory, fsync, then rename.

A reader never sees a half-written file: either the old file (or none) or the complete new one. A writer killed
mid-write (kill -9, power loss) leaves only its temporary file, ``.<name>.XXXXXXXX<suffix>``, which
:func:`remove_temp_files` deletes (nnsolve does it under its run lock). :func:`os_error_line` is the one-line form
of an OS error that every CLI prints (disk full, permissions, a file where a directory should be).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, on error delete it.

    ``suffix`` keeps the extension libraries key on (``np.savez`` appends ``.npz`` otherwise).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix if suffix is not None else path.suffix + ".tmp",
                               dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the permissions open() would
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)       # the rename itself survives a power loss
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename is None:
            exc.filename = str(path)      # a library's write error (np.savez: ENOSPC) names the file it was making
        raise


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass                          # some file systems do not sync directories
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)


#: the names :func:`atomic_path` gives its temporary files: ``.<name>.<8 random characters><suffix>``
_TEMP_NAME = re.compile(r"^\.(?P<target>.+)\.[a-z0-9_]{8}(\.[A-Za-z0-9]+)*$")


def temp_files(directory: str | os.PathLike) -> list[Path]:
    """Temporary files of :func:`atomic_path` in ``directory`` (left behind only by a writer killed mid-write)."""
    d = Path(directory)
    if not d.is_dir():
        return []
    return sorted(p for p in d.glob(".*") if p.is_file() and _TEMP_NAME.match(p.name)
                  and (d / _TEMP_NAME.match(p.name).group("target")).suffix in (".npz", ".csv", ".xml", ".txt", ".log"))


def remove_temp_files(directory: str | os.PathLike) -> list[Path]:
    """Delete the stale temporary files of ``directory`` (call it only while holding the directory's lock: another
    writer's file in progress looks the same). Returns the files removed."""
    removed = []
    for p in temp_files(directory):
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
            removed.append(p)
    return removed


_REASONS = {errno.ENOSPC: "no space left on the device (disk full)", errno.EDQUOT: "disk quota exceeded",
            errno.EROFS: "read-only file system", errno.EACCES: "permission denied", errno.EPERM: "not permitted",
            errno.ENOENT: "no such file or directory", errno.EEXIST: "exists already",
            errno.ENOTDIR: "a path component is not a directory", errno.EISDIR: "is a directory"}


def os_error_line(exc: OSError) -> str:
    """One line for an operating-system error: the file, then the reason (``out/run/data/Part_0007.npz: no space
    left on the device (disk full) [Errno 28]``)."""
    what = _REASONS.get(exc.errno) or exc.strerror or str(exc) or type(exc).__name__
    name = exc.filename if exc.filename is not None else ""
    if getattr(exc, "filename2", None):
        name = f"{name} -> {exc.filename2}"
    code = f" [Errno {exc.errno}]" if exc.errno else ""
    return f"{name}: {what}{code}" if name else f"{what}{code}"
