"""Where tasks run: in this process, a local process pool, or a Dask cluster.

Any :class:`concurrent.futures.Executor` will do. ``jobs=1`` runs tasks here,
one after the other; ``jobs=N`` a pool of N worker processes, each with its
BLAS pinned to one thread and matplotlib's Agg backend (set before numpy is
imported in the worker); ``scheduler=ADDRESS`` the executor of a Dask
``distributed.Client`` (``"local"`` starts a ``LocalCluster``). Tasks carry
paths, not arrays: each worker reads its runs from the store and writes its
result folder itself, so only small JSON comes back.

:func:`execute_task` is the worker: read, compute (:func:`sysid.analyses.analyse`),
draw, write the result folder atomically, return the outcome.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import io
import os
from pathlib import Path
import time
from typing import Any, Callable

__all__ = ["execute_task", "make_executor", "InlineExecutor"]

_ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1", "MPLBACKEND": "Agg",
               "SYSID_THREADS": "1"}   # the Welch engine's threads: the workers are the cores


def _init_worker(parent: int | None = None) -> None:
    os.environ.update(_ONE_THREAD)
    _ignore_interrupts()
    if parent is not None:
        _die_with(parent)


def _die_with(parent: int) -> None:
    """End this worker when process ``parent`` (the ``sysid run``) ends, however it ends.

    A pool worker blocked on its task queue never learns that a parent killed with
    SIGKILL is gone (it holds the queue's other end itself), and a worker in the middle
    of a task would finish it for nobody. Two guards: the kernel's parent-death signal
    (Linux; for the worker's own parent, the fork server, which exits with ``sysid
    run``), and a thread waiting on a pidfd of ``parent`` (or polling it where there is
    no pidfd). The result folders are written atomically, so dying mid-task leaves the
    previous result or none.
    """
    import signal
    import sys
    import threading

    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL))

    def gone() -> None:
        os.kill(os.getpid(), signal.SIGKILL)

    try:
        fd = os.pidfd_open(parent)
    except ProcessLookupError:  # gone already, before the guard was up
        gone()
        return
    except (AttributeError, OSError):  # no pidfd (not Linux >= 5.3): poll instead
        fd = None

    def watchdog() -> None:
        if fd is not None:
            import select

            select.select([fd], [], [])  # readable once the process has ended
        else:
            with contextlib.suppress(ProcessLookupError):
                while True:
                    with contextlib.suppress(PermissionError):  # alive, someone else's
                        os.kill(parent, 0)
                    time.sleep(0.5)
        gone()

    threading.Thread(target=watchdog, name="sysid-parent-watchdog", daemon=True).start()


def _ignore_interrupts() -> None:
    """Ctrl-C is the parent's to handle: it cancels the queued tasks and lets the running
    ones finish (each writes its result folder whole), rather than every worker dying
    with a traceback of its own."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


class InlineExecutor(cf.Executor):
    """Runs each task at submission, in this process (``jobs=1``)."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller like a pool would
            fut.set_exception(exc)
        return fut


def make_executor(jobs: int = 1, scheduler: str | None = None):
    """``(executor, close)`` for ``jobs`` local processes or a Dask ``scheduler``."""
    from ..errors import ParameterError

    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError(f"--jobs must be a positive integer, got {jobs!r}")
    if scheduler:
        try:
            import distributed
        except ImportError:
            raise ParameterError(
                "--scheduler needs Dask distributed, which is not installed: "
                "pip install 'sysid[dask]'") from None
        if scheduler == "local":
            cluster = distributed.LocalCluster(n_workers=max(jobs, 1), threads_per_worker=1,
                                               processes=True, dashboard_address=None,
                                               env=dict(_ONE_THREAD))
            client = distributed.Client(cluster)
            # the cluster's workers are this process's children: they die with it, not
            # seconds later when Dask's own heartbeat notices
            with contextlib.suppress(Exception):  # a guard only; the run works without it
                client.run(_die_with, os.getpid())
        else:
            _check_address(scheduler)
            try:
                client = distributed.Client(scheduler, timeout="10s")
                cluster = None
            except (OSError, TimeoutError) as exc:
                raise ParameterError(f"--scheduler {scheduler}: cannot connect ({exc})") from exc

        def close() -> None:
            client.close()
            if cluster is not None:
                cluster.close()
        return client.get_executor(pure=False), close
    if jobs == 1:
        return InlineExecutor(), lambda: None
    return _process_pool(jobs)


def _check_address(address: str) -> None:
    """Refuse a scheduler address Dask could not connect to, before trying for seconds."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port
    from distributed.comm.registry import backends

    from ..errors import ParameterError

    schemes = sorted(set(backends) - {"inproc"})  # inproc is this process, not a cluster
    expected = f"'local' or SCHEME://HOST:PORT with SCHEME one of {', '.join(schemes)}"
    try:
        scheme, location = parse_address(address, strict=False)  # no scheme: tcp, as Dask
    except ValueError:
        raise ParameterError(f"--scheduler {address}: not an address; expected {expected}"
                             ) from None
    if scheme not in schemes:
        raise ParameterError(f"--scheduler {address}: unknown scheme {scheme!r}; expected "
                             f"{expected}")
    try:
        host, port = parse_host_port(location)
    except ValueError:
        raise ParameterError(f"--scheduler {address}: not an address with a port number; "
                             f"expected {expected}") from None
    if not host:
        raise ParameterError(f"--scheduler {address}: no host; expected {expected}")
    if not 1 <= port <= 65535:
        raise ParameterError(f"--scheduler {address}: port {port} is not in 1..65535")


#: Imported once by the fork server, so each worker starts in milliseconds, not seconds.
_PRELOAD = ["numpy", "scipy.signal", "scipy.optimize", "pandas", "pyarrow.parquet",
            "matplotlib.pyplot", "sysid.analyses", "sysid.estimate", "sysid.fit",
            "sysid.io"]


@contextlib.contextmanager
def _interrupts_held():
    """SIGINT ignored while child processes are started, and held back here meanwhile.

    The children keep the ignored SIGINT (through fork and exec; a blocked one they
    would not), so they never see a Ctrl-C; in this process it is blocked as well,
    so one that arrives meanwhile is delivered when the block ends, not lost.
    """
    import signal
    import threading

    blocked = hasattr(signal, "pthread_sigmask")
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if blocked else None
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        yield
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
        if blocked:
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


@contextlib.contextmanager
def _interrupts_deferred():
    """A Ctrl-C that arrives inside is raised when the block is done (main thread only).

    Starting a worker is two steps (fork it, hand it the pool's queues and locks); a
    ``KeyboardInterrupt`` between them leaves a worker the pool does not know, which
    outlives the shutdown and dies with a traceback when it finds the locks gone.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending = []
    old = signal.signal(signal.SIGINT, lambda sig, frame: pending.append(sig))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if pending:
        signal.raise_signal(signal.SIGINT)  # to the handler that was there before


class _Pool(cf.ProcessPoolExecutor):
    """A process pool that starts its workers out of reach of Ctrl-C (see
    :func:`_interrupts_deferred`)."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> cf.Future:
        with _interrupts_deferred():
            return super().submit(fn, *args, **kwargs)


def _process_pool(jobs: int):
    """A pool of ``jobs`` workers forked from a server that has the libraries loaded.

    The fork server is a fresh interpreter started with BLAS pinned to one
    thread and the Agg backend (set in the environment it starts with), so
    the workers it forks inherit both; where fork servers are not available,
    workers are spawned and pinned by their initializer.
    """
    import multiprocessing

    try:
        ctx = multiprocessing.get_context("forkserver")
    except ValueError:  # no fork server on this platform
        ctx = multiprocessing.get_context("spawn")
    else:
        from multiprocessing import forkserver

        ctx.set_forkserver_preload(_PRELOAD)
        saved = {k: os.environ.get(k) for k in _ONE_THREAD}
        os.environ.update(_ONE_THREAD)
        # started with SIGINT ignored, so a Ctrl-C while it imports the preload does
        # not print its traceback, and the workers it forks never see one
        with _interrupts_held():
            try:
                forkserver.ensure_running()
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
    pool = _Pool(max_workers=jobs, mp_context=ctx, initializer=_init_worker,
                 initargs=(os.getpid(),))
    return pool, lambda: pool.shutdown(wait=True, cancel_futures=True)


# --------------------------------------------------------------------------
# the worker
# --------------------------------------------------------------------------
def _read_inputs(task: dict, type_spec) -> Any:
    from ..io import read

    if type_spec.uses == "results":
        return _upstream_results(task)
    if type_spec.per_run:
        r = task["run"]
        return read(task["run_paths"][r], allow_nan=task["allow_nan"][r])
    return [read(task["run_paths"][r], allow_nan=task["allow_nan"][r]) for r in task["runs"]]


def _upstream_results(task: dict) -> list[dict]:
    """``{run, analysis, result}`` of each result the task reads (None: it failed)."""
    from .cache import read_summary

    ups = []
    for run, folder in task["upstream"]:
        s = read_summary(folder)
        ups.append({"run": run, "analysis": Path(folder).parent.name,
                    "result": None if s is None else s.get("result")})
    return ups


def execute_task(task: dict) -> dict:
    """Compute one task and write its result folder; return its outcome (small JSON).

    A failure of the analysis itself (bad data for this run) is returned as
    ``error``, not raised, so the other tasks go on; the folder then holds
    nothing stale.
    """
    import json
    import shutil

    from .. import __version__
    from ..core import json_default
    from ..errors import SysidError
    from ..files import WriteFault, writing
    from ..io.results import write_table
    from ..analyses import Context, analyse, get
    from .cache import SUMMARY, atomic_folder

    import warnings

    # figures are drawn on Agg (matplotlib.use below); the caller's environment is left as it is:
    # a campaign run in this process (jobs=1, a notebook) must not change what its children inherit
    warnings.simplefilter("ignore", RuntimeWarning)  # as the CLI: errors are errors, not warnings
    t0 = time.perf_counter()
    spec = get(task["type"])
    out = {"analysis": task["analysis"], "type": task["type"], "run": task["run"],
           "runs": list(task["runs"]), "key": task["key"], "folder": task["folder"],
           "cached": False, "result": None, "error": None, "figures": [], "tables": []}
    try:
        from ..io import read

        inputs = _read_inputs(task, spec)
        ctx = Context(records=lambda r: read(task["run_paths"][r], allow_nan=task["allow_nan"][r]),
                      files={k: v for k, v in task["files"].items()}, tags=task["tags"],
                      root=None, runs=tuple(task["runs"]),
                      upstream=(_upstream_results(task) if spec.uses == "runs"
                                and task["upstream"] else ()))
        result = analyse(task["type"], inputs, task["params"], context=ctx)
        summary = result.summary()
        summary = json.loads(json.dumps(summary, default=json_default))
        summary.setdefault("warnings", [])   # DESIGN.md: in every result
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        from ..plot import png_from_svg, svg_bytes

        folder = Path(task["folder"])
        # a full or read-only disk names the file of the result it was writing (the
        # temporary folder is this process's business, not the user's)
        with writing(folder), atomic_folder(folder) as tmp:
            figs = []
            try:
                figs = spec.figures(result)
                for name, fig in figs:
                    # drawn once, as SVG (the report's PDF draws it as vector, its dense
                    # artists at 150 dpi); the PNG beside it is made from that SVG
                    svg = svg_bytes(fig)
                    try:
                        png = png_from_svg(svg, dpi=96)
                    except Exception:  # noqa: BLE001 - an SVG Typst cannot draw: matplotlib's
                        buf = io.BytesIO()
                        fig.savefig(buf, format="png", dpi=96)
                        png = buf.getvalue()
                    with writing(folder / f"{name}.png"):
                        (tmp / f"{name}.png").write_bytes(png)
                    out["figures"].append(f"{name}.png")
                    with writing(folder / f"{name}.svg"):
                        (tmp / f"{name}.svg").write_bytes(svg)
            finally:
                for _, fig in figs:
                    plt.close(fig)
            try:
                with writing(folder / "table.parquet"):
                    write_table(result, tmp / "table.parquet")
                out["tables"].append("table.parquet")
            except (ValueError, TypeError, ImportError) as exc:  # a table Parquet cannot hold
                out["table_note"] = f"no table: {exc}"
            doc = {"analysis": task["analysis"], "type": task["type"], "run": task["run"],
                   "runs": list(task["runs"]), "key": task["key"], "params": task["params"],
                   "sysid": __version__, "figures": out["figures"], "tables": out["tables"],
                   "result": summary}
            with writing(folder / SUMMARY):
                (tmp / SUMMARY).write_text(json.dumps(doc, indent=1, default=json_default,
                                                      allow_nan=True) + "\n", encoding="utf-8")
        out["result"] = summary
    except WriteFault:
        raise  # the disk, not this run's data: every other task would fail the same way
    except SysidError as exc:
        out["error"] = str(exc).replace("\n", " ").strip() or type(exc).__name__
    except Exception as exc:  # noqa: BLE001 - a bug on one run must not stop the campaign
        out["error"] = (f"internal error {type(exc).__name__}: "
                        f"{str(exc).replace(chr(10), ' ').strip()}")
    if out["error"] is not None:
        shutil.rmtree(task["folder"], ignore_errors=True)
    out["seconds"] = time.perf_counter() - t0
    return out
