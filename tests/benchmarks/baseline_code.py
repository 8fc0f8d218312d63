"""The package as it was at a git revision, for a benchmark's baseline (issue 21).

Not a benchmark itself: ``bench_campaign.py --loop --baseline REF`` and ``bench_demo.py
--baseline REF`` export ``sysid/`` at REF with :func:`export` and run it in children with
that folder first on ``PYTHONPATH`` and their working folder outside the checkout
(``python -c`` and ``python -m`` put the working folder first on ``sys.path``).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def export(revision: str, dest: Path) -> Path:
    """Write ``sysid/`` at ``revision`` under ``dest`` (created); return ``dest``."""
    dest.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", revision, "sysid"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest
