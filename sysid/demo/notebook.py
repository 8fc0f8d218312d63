"""``experiments/demo/explore.ipynb``: the demo campaign explored with the Python API.

Written by :func:`sysid.demo.write_demo` beside the manifest; the test suite
executes it with nbclient, so it cannot rot.
"""

from __future__ import annotations

import json

__all__ = ["notebook_json"]

_CELLS = [
    ("markdown", """# Exploring the demo campaign

Run `sysid demo` (or `sysid run experiments/demo`) first: this notebook reads the
store and the results it wrote, explores a raw log (a time slice, a zoomable view, a
spectrogram) and re-plots a figure with the same functions the pipeline uses."""),
    ("code", """import json
from pathlib import Path

import sysid
from sysid import store

catalog = store.catalog("store")       # one row per run: id, kind, fs, channels, sha256, and
# one column per tag: filter by dynamic pressure directly
catalog[catalog["tag.q_frac"] >= 0.6][["id", "kind", "fs", "duration_s", "tag.q_frac"]]"""),
    ("code", """rec = sysid.read("store/dwell-q04.parquet")
rec                                    # channels, units, roles, tags, provenance"""),
    ("code", """df = rec.between(10.0, 20.0).to_pandas()   # ten seconds of it, time-indexed
df.describe().T[["mean", "std", "min", "max"]]"""),
    ("markdown", """## A raw log, explored
`rec.plot()` is the static figure; `rec.explore()` (the `explore` extra:
`pip install 'sysid[explore]'`) a zoomable one that redraws at full resolution
where you zoom: `fig.show_dash(mode="inline")`. A spectrogram shows how the
spectrum changes over the record: here the turbulence run's modes."""),
    ("code", """turb = sysid.read("store/turb-q08.parquet")
try:
    fig = turb.explore()               # min-max decimated to 2000 points a trace until zoomed
    print(f"explore: {len(fig.data)} channels, {turb.n_samples} samples each, "
          f"first view {len(fig.to_json()) / 1e6:.2f} MB")
except ImportError as exc:             # without the extra, the static plot only
    print(exc)
turb.between(0, 60).plot();"""),
    ("code", """from sysid.estimate import spectrogram

sg = spectrogram(turb, "acc_aft", nperseg=1024, fmax=20)
sg.plot();"""),
    ("markdown", "## A result of the pipeline, and the same number from the API"),
    ("code", """stored = json.loads(Path("results/dwell-damping/dwell-q04/summary.json").read_text())
zeta = stored["result"]["zeta"]
params = stored["params"]
print(f"zeta = {zeta:.5f} +- {stored['result']['zeta_std']:.1e} (cache key {stored['key'][:12]})")"""),
    ("code", """from sysid.estimate.decay import log_decrement

res = log_decrement(rec, "strain", start=params["start"], fmin=params["fmin"],
                    fmax=params["fmax"])
assert abs(res.zeta - zeta) < 1e-12, (res.zeta, zeta)   # the pipeline's number, recomputed
res.plot();                            # the decay, the peaks used and the envelope"""),
    ("code", """from sysid.estimate.spectral import frf

H = frf(sysid.read("store/servo-sweep.parquet"), "cmd", "pos")   # the band the sweep covers
print(f"{H.freq[0]:.3g} to {H.freq[-1]:.3g} Hz")
H.to_pandas().head()"""),
    ("code", """H.plot();"""),
    ("markdown", "## The whole campaign as a table (an unchanged rerun recomputes nothing)"),
    ("code", """from sysid.campaign import runner

result = runner.run(".", report=False)
table = result.to_pandas()
assert table["cached"].all() and table["error"].isna().all()
table.head(12)"""),
    ("markdown", "## Every result as objects, and one tidy table of modes across runs"),
    ("code", """from sysid.campaign import load_results

results, modes = load_results(".")
bending = modes[(modes["analysis"] == "bending-modes") & modes["freq_hz"].between(1.2, 1.6)]
bending[["run", "q_frac", "freq_hz", "freq_std_hz", "zeta", "zeta_std"]]"""),
]


def notebook_json() -> str:
    """The notebook as nbformat 4 JSON."""
    cells = []
    for kind, src in _CELLS:
        cell = {"cell_type": kind, "id": f"cell-{len(cells)}", "metadata": {},
                "source": src.splitlines(keepends=True)}
        if kind == "code":
            cell.update(execution_count=None, outputs=[])
        cells.append(cell)
    nb = {"cells": cells, "nbformat": 4, "nbformat_minor": 5,
          "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python",
                                      "name": "python3"},
                       "language_info": {"name": "python"}}}
    return json.dumps(nb, indent=1) + "\n"
