"""tools/replace_rows.py: a rerun of some runs replaces exactly their rows of a results table."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import replace_rows  # noqa: E402

FIELDS = ["object", "seed", "touches", "rotation_axis", "rotation_deg", "chamfer_distance_30k"]


def _write(path: Path, rows: list[dict], fields: list[str] = FIELDS) -> Path:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return path


def _row(obj: str, touches: int, cd: float, **extra) -> dict:
    return {"object": obj, "seed": "0", "touches": str(touches), "rotation_axis": "none",
            "rotation_deg": "0.0", "chamfer_distance_30k": str(cd), **extra}


def _read(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_rerun_rows_replace_theirs_and_nothing_else(tmp_path: Path) -> None:
    table = _write(tmp_path / "table.csv", [_row("mug:1", 5, 0.1), _row("pybullet:mug", 5, 0.2),
                                            _row("pybullet:mug", 20, 0.3), _row("mug:1", 20, 0.4)])
    rerun = _write(tmp_path / "rerun.csv", [_row("pybullet:mug", 20, 0.9),
                                            _row("pybullet:mug", 5, 0.8)])
    assert replace_rows.main(["--rows", str(rerun), "--into", str(table)]) == 0
    got = [(r["object"], r["touches"], r["chamfer_distance_30k"]) for r in _read(table)]
    assert got == [("mug:1", "5", "0.1"), ("pybullet:mug", "5", "0.8"),
                   ("pybullet:mug", "20", "0.9"), ("mug:1", "20", "0.4")], (
        f"the table's order and its other rows must stay, the rerun's replace theirs: {got}")


def test_a_column_a_newer_evaluate_adds_is_appended_blank_elsewhere(tmp_path: Path) -> None:
    table = _write(tmp_path / "table.csv", [_row("a:1", 20, 0.1), _row("b:1", 20, 0.2)])
    rerun = _write(tmp_path / "rerun.csv", [_row("b:1", 20, 0.5, fit_precision="float32")],
                   FIELDS + ["fit_precision"])
    assert replace_rows.replace_rows(rerun, table) == 1
    rows = _read(table)
    assert [r["fit_precision"] for r in rows] == ["", "float32"]


def test_a_key_column_only_the_rerun_has_does_not_split_the_runs(tmp_path: Path) -> None:
    """A table made before evaluate wrote `strategy` still takes its rows' reruns."""
    table = _write(tmp_path / "table.csv", [_row("a:1", 20, 0.1), _row("b:1", 20, 0.2)])
    rerun = _write(tmp_path / "rerun.csv", [_row("b:1", 20, 0.5, strategy="random")],
                   FIELDS + ["strategy"])
    assert replace_rows.replace_rows(rerun, table) == 1
    rows = _read(table)
    assert [(r["object"], r["chamfer_distance_30k"], r["strategy"]) for r in rows] == [
        ("a:1", "0.1", ""), ("b:1", "0.5", "random")], rows


@pytest.mark.parametrize("case", ["no match", "missing column", "empty"])
def test_a_rerun_that_does_not_fit_the_table_fails_and_leaves_it_alone(
        tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]) -> None:
    table = _write(tmp_path / "table.csv", [_row("a:1", 20, 0.1)])
    before = table.read_text()
    if case == "no match":
        rerun = _write(tmp_path / "rerun.csv", [_row("a:1", 40, 0.5)])
    elif case == "missing column":
        rerun = _write(tmp_path / "rerun.csv", [{k: v for k, v in _row("a:1", 20, 0.5).items()
                                                 if k != "chamfer_distance_30k"}], FIELDS[:-1])
    else:
        rerun = _write(tmp_path / "rerun.csv", [])
    assert replace_rows.main(["--rows", str(rerun), "--into", str(table)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("replace_rows: error:") and err.count("\n") == 1, err
    assert table.read_text() == before, "a failed splice must not touch the table"
