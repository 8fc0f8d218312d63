"""File plumbing every layer needs: atomic writes and content hashes.

This is the ground floor: it imports nothing from sysid but its errors, so
readers, core objects, estimators and the store can all use it without
importing each other.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_path", "file_sha256", "stale_temporaries", "check_output", "WriteFault",
           "writing"]

_HASH_CHUNK = 1 << 22

#: Errors of the disk rather than of the data: a full disk or quota, a file too large,
#: a read-only mount. Only writes give them, so naming the file being written is right.
_DISK_FAULTS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS}


class WriteFault(OSError):
    """A file could not be written because of the disk (full, quota, read-only).

    ``str()`` is one line naming the file and, once a caller has set ``stage``,
    the stage: ``writing results/frf/run1/table.parquet (analyses): no space
    left on device``.
    """

    stage: str | None = None

    def __str__(self) -> str:
        where = f" ({self.stage})" if self.stage else ""
        return f"writing {self.filename}{where}: {(self.strerror or '').lower()}"


@contextlib.contextmanager
def writing(path: str | os.PathLike) -> Iterator[None]:
    """A disk fault (see :class:`WriteFault`) raised inside names ``path``."""
    try:
        yield
    except WriteFault:
        raise
    except OSError as exc:
        if exc.errno not in _DISK_FAULTS:
            raise
        raise WriteFault(exc.errno, exc.strerror or os.strerror(exc.errno),
                         os.fspath(path)) from exc


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left as
    it was (absent, or the previous version).

    Examples
    --------
    >>> with atomic_path("out.parquet") as tmp:      # doctest: +SKIP
    ...     pq.write_table(table, tmp)
    """
    target = Path(path)
    with writing(target):
        target.parent.mkdir(parents=True, exist_ok=True)
        for old in stale_temporaries(target):  # left by a writer that was killed
            with contextlib.suppress(OSError):
                old.unlink()
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp",
                                   dir=target.parent)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are ordinary files
        tmp_path = Path(tmp)
        try:
            yield tmp_path
            os.replace(tmp_path, target)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()
            raise


def check_output(path: str | os.PathLike, what: str = "output",
                 suffixes: tuple[str, ...] = ()) -> Path:
    """``path`` if a file can be written there (checked before any work is done).

    Its nearest existing folder must be a writable folder, and its suffix one
    of ``suffixes`` when given. Raises ``OSError`` (or ``ValueError`` for the
    suffix, a ParameterError) whose message names the path, so a command refuses every output
    before computing and never leaves some outputs written and others not.
    """
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        from .errors import ParameterError

        raise ParameterError(f"{p}: the {what} must end in {' or '.join(suffixes)}, "
                         f"got {p.suffix or 'no suffix'!r}")
    if p.is_dir():
        raise IsADirectoryError(f"{p}: the {what} is a folder, not a file name")
    probe = p.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise NotADirectoryError(f"{p}: cannot write the {what} there: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise PermissionError(f"{p}: cannot write the {what}: {probe} is not writable")
    return p


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def stale_temporaries(target: str | os.PathLike) -> list[Path]:
    """Temporary files of ``target`` (``.NAME.PID.XXXX.tmp``) whose writer is dead.

    :func:`atomic_path` names its temporaries after the writing process, so
    the ones a killed writer left behind can be told from those of a writer
    still at work, and are removed by the next write of the same target.
    A temporary of the old naming (no pid) counts as stale.
    """
    t = Path(target)
    out = []
    for p in t.parent.glob(f".{t.name}.*.tmp"):
        parts = p.name[len(t.name) + 2:-4].split(".")
        pid = int(parts[0]) if len(parts) >= 2 and parts[0].isdigit() else None
        if pid is None or (pid != os.getpid() and not _alive(pid)):
            out.append(p)
    return sorted(out)


def file_sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_HASH_CHUNK):
            h.update(chunk)
    return h.hexdigest()
