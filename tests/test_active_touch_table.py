"""tools/active_touch_table.py's goal intervals: a bootstrap over objects, seeds kept together."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import active_touch_table as table  # noqa: E402

OBJECTS = [f"shape:{i}" for i in range(10)]
RUNS = [(obj, seed) for obj in OBJECTS for seed in ("0", "1", "2")]


def _difference(a: np.ndarray, b: np.ndarray):
    return lambda w: table._weighted_mean(w, a) - table._weighted_mean(w, b)


def test_a_difference_every_run_shares_has_no_spread():
    rng = np.random.default_rng(1)
    base = rng.uniform(0.5, 0.9, len(RUNS))
    low, high = table.object_bootstrap(RUNS, _difference(base + 0.02, base))
    assert abs(low - 0.02) < 1e-12 and abs(high - 0.02) < 1e-12, (low, high)


def test_a_mean_gain_made_by_one_object_is_not_a_sure_one():
    base = np.full(len(RUNS), 0.8)
    gain = base.copy()
    gain[:3] += 0.3  # shape:0, on all three seeds: the mean gains 0.03
    low, high = table.object_bootstrap(RUNS, _difference(gain, base))
    assert low <= 0.0 < 0.03 < high, f"interval {low:.3f} .. {high:.3f} should include 0"


def test_seeds_of_one_object_are_resampled_together():
    """Runs as independent draws would narrow the interval; the objects' own spread is kept."""
    rng = np.random.default_rng(2)
    per_object = rng.normal(0.0, 0.05, len(OBJECTS))
    diff = np.repeat(per_object, 3) + rng.normal(0.0, 0.001, len(RUNS))
    zeros = np.zeros(len(RUNS))
    low, high = table.object_bootstrap(RUNS, _difference(diff, zeros))
    as_runs = [(f"{obj}/{seed}", seed) for obj, seed in RUNS]  # every run its own object
    low_i, high_i = table.object_bootstrap(as_runs, _difference(diff, zeros))
    assert high - low > 1.4 * (high_i - low_i), (
        f"object interval {high - low:.4f} vs independent-runs interval {high_i - low_i:.4f}")


def test_runs_without_a_value_are_left_out_not_counted_as_zero():
    values = np.array([0.8, np.nan] * (len(RUNS) // 2))
    weights = np.ones((1, len(RUNS)))
    assert abs(table._weighted_mean(weights, values)[0] - 0.8) < 1e-12


def test_the_interval_is_the_same_on_every_run_of_the_tool():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(0.5, 0.9, len(RUNS)), rng.uniform(0.5, 0.9, len(RUNS))
    assert table.object_bootstrap(RUNS, _difference(a, b)) == \
        table.object_bootstrap(RUNS, _difference(a, b))


def _write_runs(path: Path, runs, cd30k: float, fscore: float, extra: str = "") -> None:
    """A results CSV of ``runs`` (object, seed) at 10 touches, all with the same metrics."""
    path.write_text("object,seed,touches,chamfer_distance_30k,fscore_1pct\n"
                    + "".join(f"{o},{s},10,{cd30k},{fscore}\n" for o, s in runs) + extra)


def test_compare_pairs_two_result_files_by_run(tmp_path, monkeypatch, capsys):
    _write_runs(tmp_path / "first.csv", RUNS, 0.0001, 0.9)
    _write_runs(tmp_path / "second.csv", RUNS, 0.0002, 0.8, extra="extra:1,0,10,0.1,0.1\n")
    monkeypatch.setattr(table, "RESULTS", tmp_path)
    assert table.main(["--compare", "first", "second"]) == 0
    out = capsys.readouterr().out
    assert "30 runs at 10 touches: F@1% +0.100 (+0.100 to +0.100)" in out, out
    assert "CD30k 50.0 % below (50.0 to 50.0 %)" in out, out
    assert table.main(["--compare", "first", "missing"]) == 1


def test_compare_joins_result_files_named_with_a_plus(tmp_path, monkeypatch, capsys):
    """One configuration's runs on several seeds lie in one file per seed: "a+b" joins them, and
    a run in two of the joined files is an error (it would be counted twice)."""
    for seed in ("0", "1"):
        runs = [(o, seed) for o in OBJECTS]
        _write_runs(tmp_path / f"first_{seed}.csv", runs, 0.0001, 0.9)
        _write_runs(tmp_path / f"second_{seed}.csv", runs, 0.0004, 0.7)
    monkeypatch.setattr(table, "RESULTS", tmp_path)
    assert table.main(["--compare", "first_0+first_1", "second_0+second_1"]) == 0
    out = capsys.readouterr().out
    assert "20 runs at 10 touches: F@1% +0.200" in out, out
    assert "CD30k 75.0 % below" in out, out
    assert table.main(["--compare", "first_0+first_0", "second_0"]) == 1
    assert "repeats runs" in capsys.readouterr().err
