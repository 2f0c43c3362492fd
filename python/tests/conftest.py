"""Shared fixtures: where the recorded Gymnasium data is (tests/data/gymnasium)."""

import csv
import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = pathlib.Path(os.environ.get("SMARTTAXI_TEST_DATA", ROOT / "tests" / "data")) / "gymnasium"


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="session")
def data():
    return DATA
