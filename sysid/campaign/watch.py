"""``sysid run --watch``: rerun a campaign whenever its manifest or raw files change.

:func:`watch` runs the campaign once, then polls (``os.stat``: modification
time, size and inode; no extra dependency) the manifest, the files it names
(each run's raw file, the model and reference files of the analyses) and the
files under the campaign's ``raw/`` folder. When the manifest or a file it
names changes, the campaign is run again: the content-hash cache recomputes
only what depends on the change, and the report is rebuilt only when an
outcome changed.

A file being written is waited for: the manifest and every file it names
must have kept their size and modification time for ``settle`` seconds
before a cycle starts. That cannot see a writer that pauses for longer, so
once the cycle has read the run files they are looked at again: one that
changed while it was read makes the cycle start over (nothing of it is
reported, no analysis or report is made from the half-written file). A
file the manifest names that does not exist (yet) is not waited for: the
cycle reports the manifest's ``file ... not found`` error, and the file's
arrival starts the next cycle. A manifest that is invalid while it is being
edited gives its one-line error; the watch goes on. Files under ``raw/``
that the manifest does not name cannot change a result and start no cycle;
they are listed with the next cycle's changes.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, NamedTuple

from ..errors import ManifestError, ParameterError, SysidError
from .manifest import MANIFEST

__all__ = ["watch", "WatchCycle", "RAW"]

#: The folder of a campaign whose files are watched even when the manifest does not name them.
RAW = "raw"


class _State(NamedTuple):
    """What polling compares: a file's modification time, size and inode."""

    mtime_ns: int
    size: int
    ino: int


def _stat(path: Path) -> _State | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    if not _is_regular(st.st_mode):
        return None
    return _State(st.st_mtime_ns, st.st_size, st.st_ino)


def _is_regular(mode: int) -> bool:
    import stat

    return stat.S_ISREG(mode)


@dataclass
class WatchCycle:
    """One run of a watched campaign: what set it off and what came of it.

    Attributes
    ----------
    number : int
        1 for the run at the start, then 2, 3, ...
    changes : list of str
        What changed since the previous cycle, e.g. ``"raw/dwell_q10.csv added"``,
        ``"campaign.toml changed"`` (empty for the first cycle).
    result : CampaignResult or None
        The run's outcome, or None when it stopped with an error.
    error : Exception or None
        The :class:`~sysid.errors.SysidError` or ``OSError`` that stopped the
        run (an invalid manifest, a file it names missing); the watch goes on.
    started : float
        Wall-clock time (``time.time()``) the cycle started.
    seconds : float
        How long it took.
    """

    number: int
    changes: list = field(default_factory=list)
    result: Any = None
    error: BaseException | None = None
    started: float = 0.0
    seconds: float = 0.0
    #: files that changed while this cycle read them: it is redone, never reported
    changed_while_read: list = field(default_factory=list)

    @property
    def message(self) -> str | None:
        """The error as one line, or None."""
        if self.error is None:
            return None
        return str(self.error).replace("\n", " ").strip() or type(self.error).__name__

    def summary(self) -> dict:
        """One JSON line of ``sysid run --watch --json``: ``cycle``, ``changes``, and either
        the ``sysid run --json`` keys (``runs``, ``analyses``, ``report``, ``failed``) or
        ``error``."""
        out: dict = {"cycle": self.number, "changes": list(self.changes),
                     "started": time.strftime("%Y-%m-%dT%H:%M:%S",
                                              time.localtime(self.started)),
                     "cycle_seconds": self.seconds}
        if self.result is not None:
            out.update(self.result.summary())
        else:
            out["error"] = self.message
        return out


class _Watched:
    """The files a campaign's outcome depends on, the raw folder, and their states."""

    def __init__(self, manifest: Path) -> None:
        self.manifest = manifest
        self.root = manifest.parent
        self._manifest_state: _State | None = None
        self._named: set[Path] = set()

    def named(self) -> set[Path]:
        """The manifest and the files it names (re-read only when the manifest changed)."""
        st = _stat(self.manifest)
        if st != self._manifest_state:
            self._manifest_state = st
            self._named = named_files(self.manifest)
        return {self.manifest} | self._named

    def scan(self, also: set[Path]) -> tuple[dict, set[Path]]:
        """``({path: state or None}, named)`` over the named files, ``raw/`` and ``also``."""
        named = self.named()
        paths = set(named) | set(also) | set(_raw_files(self.root / RAW))
        return {p: _stat(p) for p in paths}, named

    def show(self, path: Path) -> str:
        try:
            return path.relative_to(self.root).as_posix()
        except ValueError:
            return str(path)


def named_files(manifest: str | os.PathLike) -> set[Path]:
    """The files a manifest names (runs' ``file``, analyses' model and reference files).

    Read leniently, without the manifest's checks: a manifest that names a
    missing file, or has other errors, still gives the files it names, so
    their arrival can be watched for; one that is not valid TOML gives none.
    """
    from ..analyses import registry

    src = Path(manifest)
    root = src.parent
    try:
        doc = tomllib.loads(src.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # the cycle's load gives the error line
        return set()
    names = []
    runs = doc.get("runs")
    for r in runs if isinstance(runs, list) else []:
        if isinstance(r, dict):
            names.append(r.get("file"))
    types = registry()
    entries = doc.get("analyses")
    for a in entries if isinstance(entries, list) else []:
        spec = types.get(a.get("type")) if isinstance(a, dict) and isinstance(
            a.get("type"), str) else None
        if spec is not None:
            names += [a.get(k.name) for k in spec.keys if k.kind == "file"]
    out = set()
    for name in names:
        if isinstance(name, str) and name and "\x00" not in name:
            try:
                out.add((root / name).resolve(strict=False))
            except (OSError, RuntimeError):  # a symlink loop: the manifest check reports it
                pass
    return out


def _raw_files(folder: Path) -> list[Path]:
    """Files under ``folder`` (hidden ones, editors' and copiers' temporaries, left out)."""
    out = []
    for base, dirs, files in os.walk(folder):
        dirs[:] = [d for d in dirs if not d.startswith(".")]
        out += [Path(base, f).resolve(strict=False) for f in files
                if not f.startswith(".") and not f.endswith("~")]
    return out


def _changes(before: dict, now: dict, named: set[Path], show) -> tuple[list[str], bool]:
    """What changed from ``before`` to ``now`` (named files first) and whether a named one did."""
    lines, others, hit = [], [], False
    for p in sorted(now, key=lambda q: (q not in named, show(q))):
        old, new = before.get(p), now[p]
        if old == new:
            continue
        what = "added" if old is None else "removed" if new is None else "changed"
        if p in named:
            hit = True
            lines.append(f"{show(p)} {what}")
        else:
            others.append(f"{show(p)} {what} (not in the manifest)")
    return lines + others, hit


def watch(path: str | os.PathLike, *, jobs: int = 1, scheduler: str | None = None,
          interval: float = 0.5, settle: float = 1.0,
          on_cycle: Callable[[WatchCycle], Any] | None = None,
          on_wait: Callable[[list], Any] | None = None,
          stop: threading.Event | None = None, max_cycles: int | None = None,
          report: bool = True, reports_dir: str | os.PathLike | None = None) -> int:
    """Run the campaign at ``path``, then again each time its inputs change.

    Parameters
    ----------
    path : path-like
        The campaign folder (or its ``campaign.toml``); the manifest must exist
        when the watch starts.
    jobs, scheduler, report, reports_dir
        As for :func:`sysid.campaign.runner.run`, each cycle.
    interval : float
        Seconds between two polls of the files (default 0.5).
    settle : float
        Seconds the manifest and the files it names must have kept their size
        and modification time before a cycle reads them (default 1.0): a run
        file still being written is waited for. A writer that pauses longer
        than ``settle`` can still be caught mid-write; the files are looked at
        again once the cycle has read them, and a cycle that read a file which
        changed meanwhile is redone (not reported) once it has settled again.
    on_cycle : callable, optional
        Called with each :class:`WatchCycle` when it is done (its ``result``
        or its ``error``).
    on_wait : callable, optional
        Called with the names of the files being waited for, each time that
        list changes to a non-empty one.
    stop : threading.Event, optional
        Set it (from another thread) to end the watch; a cycle in progress
        is finished first.
    max_cycles : int, optional
        End after this many cycles (default: watch until stopped).

    Returns
    -------
    int
        The number of cycles completed.

    Notes
    -----
    ``KeyboardInterrupt`` (Ctrl-C) ends the watch cleanly, between cycles or
    during one, and :func:`watch` returns: every file a cycle writes (store,
    result folders, report) is written whole and renamed into place, so an
    interrupted cycle leaves each one as it was or complete; with ``jobs > 1``
    the tasks already running are finished, the queued ones cancelled and the
    worker processes ended. The next run recomputes what the interrupted one
    did not finish.
    """
    from .runner import run

    for name, v, positive in (("interval", interval, True), ("settle", settle, False)):
        number = isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v < float("inf")
        if not number or (positive and v == 0):
            raise ParameterError(f"--{name} must be a {'positive' if positive else 'non-negative'}"
                                 f" number of seconds, got {v!r}")
    if max_cycles is not None and (isinstance(max_cycles, bool) or not isinstance(max_cycles, int)
                                   or max_cycles < 1):
        raise ParameterError(f"max_cycles must be a positive integer, got {max_cycles!r}")
    p = Path(path)
    manifest = (p / MANIFEST if p.is_dir() else p).absolute()
    if not manifest.is_file():
        raise ManifestError(f"{manifest}: no campaign manifest ({MANIFEST}) found")
    watched = _Watched(manifest)
    stop = threading.Event() if stop is None else stop
    interrupted = threading.Event()
    seen: dict | None = None          # the states the last cycle started from
    since: dict = {}                  # path -> (state, monotonic time it was first seen so)
    waiting: list = []
    cycles = 0
    with _interrupts_stop(stop, interrupted):
        try:
            while not stop.is_set():
                now, named = watched.scan(set(seen or ()))
                t = time.monotonic()
                for q, st in now.items():
                    if q not in since or since[q][0] != st:
                        since[q] = (st, t)
                changes, hit = ([], True) if seen is None else _changes(seen, now, named,
                                                                         watched.show)
                busy = sorted(watched.show(q) for q in named if now[q] is not None
                              and not _settled(now[q], since[q][1], settle)) if hit else []
                if busy and busy != waiting and on_wait is not None:
                    on_wait(busy)
                waiting = busy
                if hit and not busy:
                    cycle = _cycle(run, manifest, cycles + 1, changes, jobs=jobs,
                                   scheduler=scheduler, report=report, reports_dir=reports_dir,
                                   on_ingested=_unchanged_since(now, named, watched.show))
                    if interrupted.is_set():  # the cycle was cut short: not an outcome
                        break
                    if cycle.changed_while_read:
                        # read mid-write by a writer that paused longer than --settle: the
                        # cycle is redone once the file has settled again (``seen`` is kept,
                        # so the next scan finds the change)
                        if on_wait is not None:
                            on_wait(cycle.changed_while_read)
                        continue
                    cycles += 1
                    seen = {q: st for q, st in now.items() if st is not None or q in named}
                    if on_cycle is not None:
                        on_cycle(cycle)
                    if max_cycles is not None and cycles >= max_cycles:
                        break
                    continue  # look again at once: files may have changed during the cycle
                stop.wait(interval)
        except KeyboardInterrupt:
            pass
        except BaseException:
            # a Ctrl-C surfaces as KeyboardInterrupt, or as whatever the code it cut
            # short made of it (an import it broke off raises ImportError)
            if not interrupted.is_set():
                raise
    return cycles


@contextlib.contextmanager
def _interrupts_stop(stop: threading.Event, interrupted: threading.Event):
    """In the main thread, SIGINT sets ``stop`` and ``interrupted`` before it raises
    KeyboardInterrupt, so a cycle that swallows the exception still ends the watch."""
    import signal

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(sig, frame):
        interrupted.set()
        stop.set()
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _settled(state: _State, seen_since: float, settle: float) -> bool:
    """Unchanged for ``settle`` s: by its modification time, or as polling saw it (for
    a clock that differs from the file server's)."""
    age = time.time() - state.mtime_ns / 1e9
    return age >= settle or time.monotonic() - seen_since >= settle


class _ChangedWhileRead(Exception):
    """The files named in ``args[0]`` changed between the scan and the end of their read."""


def _unchanged_since(states: dict, named: set[Path], show) -> Callable[[], None]:
    """A check for the moment the run files have been read: each named file still has
    the state the cycle started from, or :class:`_ChangedWhileRead`."""
    def check() -> None:
        moved = sorted(show(q) for q in named if _stat(q) != states.get(q))
        if moved:
            raise _ChangedWhileRead(moved)
    return check


def _cycle(run, manifest: Path, number: int, changes: list, **kwargs) -> WatchCycle:
    started, t0 = time.time(), time.perf_counter()
    cycle = WatchCycle(number, changes, started=started)
    try:
        cycle.result = run(manifest, **kwargs)
    except _ChangedWhileRead as exc:
        cycle.changed_while_read = list(exc.args[0])
    except (SysidError, OSError) as exc:
        cycle.error = exc
    cycle.seconds = time.perf_counter() - t0
    return cycle
