"""experiments/seed_spread.py: its seed ranges, its table on hand-made
rows, and one-line errors for bad input."""
from __future__ import annotations

import importlib.util

import pytest

from conftest import ROOT

spec = importlib.util.spec_from_file_location("seed_spread", ROOT / "experiments" / "seed_spread.py")
seed_spread = importlib.util.module_from_spec(spec)
spec.loader.exec_module(seed_spread)


def test_seed_ranges():
    assert seed_spread.seed_range("1-3") == [1, 2, 3]
    assert seed_spread.seed_range("7") == [7]
    for bad in ("3-1", "0-2", "a-b"):
        with pytest.raises(ValueError):
            seed_spread.seed_range(bad)


def row(f1, door, passage):
    return {"f1": f1, "door_open": door, "passage_open": passage}


def test_table_counts_open_maps_and_names_the_closed_seeds():
    rows = [("w", 1, {"fm": row(0.8, 1.0, 1.0), "ism": row(0.2, 1.0, 1.0)}),
            ("w", 2, {"fm": row(0.6, 0.0, 1.0), "ism": row(0.4, 0.0, 0.0)}),
            ("v", 1, {"fm": {"f1": 0.5}, "ism": {"f1": 0.1}})]
    lines = seed_spread.table(rows, ["w", "v"])
    assert lines[2] == "| w | fm | 0.700 | 0.600 | 1/2 | 2/2 | 2 |"
    assert lines[3] == "| w | ism | 0.300 | 0.200 | 1/2 | 1/2 | 2 |"
    assert lines[4] == "| v | fm | 0.500 | 0.500 | no doorway | no doorway | no doorway |"


@pytest.mark.parametrize("args, says", [
    (["--world", "no_such_world", "--seeds", "1-1"], "no world 'no_such_world'"),
    (["--world", "doorway", "--seeds", "2-1"], "--seeds 2-1"),
    (["--world", "doorway", "--params", "/no/such.json"], "--params /no/such.json"),
])
def test_bad_input_is_one_line_and_exit_1(args, says, capsys):
    assert seed_spread.main(args) == 1
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1 and "Traceback" not in err
