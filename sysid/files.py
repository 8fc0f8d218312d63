"""File plumbing every layer needs: atomic writes and content hashes.

This is the ground floor: it imports nothing from sysid, so readers, core
objects, estimators and the store can all use it without importing each other.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_path", "file_sha256", "stale_temporaries"]

_HASH_CHUNK = 1 << 22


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
