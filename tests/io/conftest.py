"""Fixtures for the reader tests: the small generated files and their truth."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """``tests/data``: small files rebuilt by ``tests/data/make_files.py``."""
    return DATA


@pytest.fixture(scope="session")
def truth():
    """The ``make_files`` module: the sample rate and signals the files hold."""
    spec = importlib.util.spec_from_file_location("sysid_test_make_files", DATA / "make_files.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
