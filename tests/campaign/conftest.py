"""A small campaign built from the demo's simulated raw files (known truth):
a servo sweep and step, three dwells at different q_frac, two impact runs in
two configurations."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import pytest
import tomli_w

RUNS = ["servo-sweep", "servo-step", "dwell-q00", "dwell-q04", "dwell-q08",
        "hammer-nofoam-notip", "hammer-foam-notip"]

ANALYSES = [
    {"id": "servo-tf", "type": "tfest", "runs": ["servo-sweep"], "input": "cmd",
     "output": "pos", "poles": 2, "zeros": 0, "band": [0.5, 8.0], "delay": "auto",
     "validate": "servo-step", "models": [{"name": "with zero", "poles": 2, "zeros": 1}]},
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
    {"id": "gvt", "type": "hammer", "select": {"kind": "impact"}, "force": "force",
     "response": "acc_tip"},
    {"id": "foam", "type": "compare", "of": "gvt", "quantity": "zeta", "near_hz": 1.4,
     "groups": {"no foam": {"config": "-Foam,-Tip"}, "foam": {"config": "+Foam,-Tip"}}},
    {"id": "handbook", "type": "correlate", "of": "dwell-damping",
     "reference": {"first_bending": 1.45}, "reference_name": "handbook"},
]


@pytest.fixture(scope="session")
def demo_folder(tmp_path_factory) -> Path:
    from sysid.demo import write_demo

    return write_demo(tmp_path_factory.mktemp("demo"))


@pytest.fixture(scope="session")
def truth(demo_folder) -> dict:
    return json.loads((demo_folder / "truth.json").read_text())


def make_campaign(demo_folder: Path, root: Path, *, analyses=ANALYSES, runs=RUNS) -> Path:
    """Copy the chosen demo runs into ``root/experiments/small`` with a manifest."""
    doc = tomllib.loads((demo_folder / "campaign.toml").read_text())
    folder = root / "experiments" / "small"
    (folder / "raw").mkdir(parents=True)
    chosen = [r for r in doc["runs"] if r["id"] in runs]
    for r in chosen:
        shutil.copy2(demo_folder / r["file"], folder / r["file"])
    manifest = {"name": "small", "description": "servo, dwells & <GVT> \"subset\" $\\foo$",
                "runs": chosen, "analyses": list(analyses)}
    (folder / "campaign.toml").write_text(tomli_w.dumps(manifest))
    return folder


@pytest.fixture
def small(demo_folder, tmp_path) -> Path:
    return make_campaign(demo_folder, tmp_path)
