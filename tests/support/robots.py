"""Robot data several test modules read: the shipped robot file as TOML, the paper's Table 2."""

from __future__ import annotations

import csv
import tomllib

import numpy as np

import kinematics
from tests.conftest import DATA

SHIPPED = tomllib.loads(kinematics.DEFAULT_ROBOT_FILE.read_text())


def load_table2():
    with open(DATA / "table2.csv", newline="") as fh:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    q = np.array([[r[f"q{i}_deg"] for i in range(1, 6)] for r in rows])
    actual = np.array([[r[f"actual_{a}_mm"] for a in "xyz"] for r in rows])
    model = np.array([[r[f"model_{a}_mm"] for a in "xyz"] for r in rows])
    return q, actual, model
