"""The child process that bounds a v7.3 read dies with its parent and on its own time (issue 19)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="parent-death signal and /proc are Linux's")

# libhdf5 spinning on a damaged file, as the child sees it: a busy loop that never returns
_SPIN = textwrap.dedent("""
    import os, sys
    from pathlib import Path
    from sysid.io import mat

    def spin(path):
        Path(sys.argv[2]).write_text(str(os.getpid()))
        while True:
            pass

    mat._walk_v73 = spin
    mat.V73_TIMEOUT_S = float(sys.argv[3])
    {call}
""")


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")  # a zombie has stopped running; its new parent reaps it


def _wait_for(what, limit: float = 120.0) -> bool:
    # a poll, not a timing: the limit only keeps a regression from hanging the suite
    end = time.monotonic() + limit
    while time.monotonic() < end:
        if what():
            return True
        time.sleep(0.05)
    return False


def _spinning_child(tmp_path, call: str, timeout: float):
    f = tmp_path / "run.mat"
    f.write_bytes(b"\0" * 1024)
    pid_file = tmp_path / "child.pid"
    script = _SPIN.format(call=call)
    parent = subprocess.Popen([sys.executable, "-c", script, str(f), str(pid_file),
                               str(timeout)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    assert _wait_for(lambda: pid_file.exists() and pid_file.read_text()), parent.communicate()
    return parent, int(pid_file.read_text())


def test_the_child_dies_when_its_parent_is_killed(tmp_path):
    parent, child = _spinning_child(tmp_path, "mat._load_v73(Path(sys.argv[1]))", 3600.0)
    try:
        assert not _gone(child)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        assert _wait_for(lambda: _gone(child)), f"child {child} outlived its killed parent"
    finally:
        if not _gone(child):
            os.kill(child, signal.SIGKILL)


def test_the_child_ends_on_its_own_time_limit(tmp_path):
    # a parent that never kills it (stuck elsewhere): the child's own alarm ends it
    call = textwrap.dedent("""
        import multiprocessing
        recv, send = multiprocessing.Pipe(duplex=False)
        p = multiprocessing.get_context("fork").Process(
            target=mat._v73_child, args=(sys.argv[1], send, os.getpid(), mat.V73_TIMEOUT_S))
        p.start()
        p.join()
        print(p.exitcode)
    """)
    parent, child = _spinning_child(tmp_path, call, 0.5)
    try:
        out, err = parent.communicate(timeout=300)
        assert out.strip() == str(-signal.SIGALRM), err
        assert _gone(child)
    finally:
        if parent.poll() is None:
            parent.kill()
        if not _gone(child):
            os.kill(child, signal.SIGKILL)
