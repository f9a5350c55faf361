"""Result files: strict JSON and atomic writes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from crowdplan.core import OutputError
from crowdplan.fileio import to_json, write_csv, write_json


def test_non_finite_values_become_null_also_inside_arrays():
    text = to_json({"a": np.array([1.0, np.inf]), "b": [np.nan], "c": np.float32(-np.inf)})
    assert "Infinity" not in text and "NaN" not in text
    assert json.loads(text) == {"a": [1.0, None], "b": [None], "c": None}


def test_writes_are_whole_and_errors_name_the_path(tmp_path):
    path = write_json(tmp_path / "r.json", {"x": 1})
    assert json.loads(path.read_text()) == {"x": 1}
    write_csv(tmp_path / "r.csv", ["x", "y"], [[1, 2]])
    assert (tmp_path / "r.csv").read_text() == "x,y\n1,2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.json"]  # no temp files
    with pytest.raises(OutputError, match="missing"):
        write_json(tmp_path / "missing" / "r.json", {})
