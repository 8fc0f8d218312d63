"""Parquet run files: metadata and columns must agree (issue 11)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import sysid
from sysid.errors import FormatError
from sysid.io import parquet


def _run_file(path, channel_names):
    rec = sysid.Record(np.c_[np.arange(8.0), np.ones(8)], fs=8.0,
                       channels=[sysid.Channel("cmd", "deg"), sysid.Channel("pos", "mm")], id="r")
    meta = rec.metadata()
    meta["channels"] = [dict(c, name=n) for c, n in zip(meta["channels"], channel_names)]
    table = pa.Table.from_arrays([pa.array(rec.data[:, k]) for k in range(2)], names=["cmd", "pos"])
    pq.write_table(table.replace_schema_metadata({parquet.META_KEY: json.dumps(meta)}), path)


def test_metadata_naming_a_channel_without_a_column_is_refused(tmp_path):
    _run_file(tmp_path / "ok.parquet", ["cmd", "pos"])
    assert sysid.read(tmp_path / "ok.parquet").names == ["cmd", "pos"]
    _run_file(tmp_path / "bad.parquet", ["cmd", "pos_damaged"])
    with pytest.raises(FormatError, match=r"bad\.parquet: corrupt Parquet run file: the sysid "
                                          r"metadata lists channels \['cmd', 'pos_damaged'\] but "
                                          r"the columns are \['cmd', 'pos'\]"):
        sysid.read(tmp_path / "bad.parquet")


def test_metadata_listing_fewer_channels_than_columns_is_refused(tmp_path):
    _run_file(tmp_path / "bad.parquet", ["cmd"])
    with pytest.raises(FormatError, match=r"bad\.parquet: .*lists channels \['cmd'\] but the "
                                          r"columns are \['cmd', 'pos'\]"):
        sysid.read(tmp_path / "bad.parquet")


def test_damaged_kind_in_the_metadata_names_the_file(tmp_path):
    rec = sysid.Record(np.c_[np.arange(8.0)], fs=8.0, channels=[sysid.Channel("cmd")], id="r")
    meta = dict(rec.metadata(), kind="oteer")
    table = pa.Table.from_arrays([pa.array(rec.data[:, 0])], names=["cmd"])
    pq.write_table(table.replace_schema_metadata({parquet.META_KEY: json.dumps(meta)}),
                   tmp_path / "bad.parquet")
    with pytest.raises(FormatError, match=r"bad\.parquet: corrupt sysid metadata in Parquet "
                                          r"footer \(invalid kind 'oteer'"):
        sysid.read(tmp_path / "bad.parquet")
