#!/usr/bin/env python3
"""The figures README.md and docs/*.md quote, each recomputed from the generated file it comes from.

    python tools/doc_figures.py            # check: every figure and table, OK or what differs
    python tools/doc_figures.py --write    # after a regeneration: rewrite what differs, then
                                           # reread the prose around each rewritten figure

FIGURES is the registry of quoted figures: the doc, the quoted text with `{}` where each number
stands (whitespace matches any line wrapping; the text must occur once in the doc), and one source
per `{}`: a statistic of a CSV column in docs/results/, a number in docs/benchmarks.md, a key of a
metrics JSON, or a cell of what a tools/*.py generator prints. A figure agrees when its source,
rounded to the digits the doc shows, reads the same. TABLES are whole tables (with their captions
and notes) that a generator prints; they must appear in the doc as printed.
tests/test_doc_figures.py fails on any difference and names the doc, the quoted value and the
source value.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import functools
import importlib
import inspect
import io
import json
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TOOLS = ROOT / "tools"
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))

import real_object_tables  # noqa: E402  (a sibling tool: its CSV reader and mean)

NUMBER = r"(-?\d+(?:\.\d+)?)"
STATS: dict[str, Callable[[list[float]], float]] = {
    "mean": real_object_tables.mean,
    "std": lambda v: float(np.std(v)),  # population std (ddof 0), as every table's "±"
    "min": min,
    "max": max,
    "first": lambda v: v[0],
    "last": lambda v: v[-1],  # the latest rerun of a section
}


class SourceError(RuntimeError):
    """A source file, column, section or cell that is not there."""


# ---------------------------------------------------------------------------------------- sources


@functools.cache
def csv_rows(stem: str) -> list[dict]:
    """docs/results/<stem>.csv, numbers as floats (tools/real_object_tables.py's reader)."""
    data = real_object_tables.rows(stem)
    if not data:
        raise SourceError(f"docs/results/{stem}.csv is missing or empty")
    return data


@functools.cache
def printed(tool: str) -> str:
    """What tools/<tool>.py prints (its main() with no arguments)."""
    module = importlib.import_module(tool)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = module.main([]) if inspect.signature(module.main).parameters else module.main()
    if code:
        raise SourceError(f"tools/{tool}.py exited with {code}")
    return out.getvalue()


@functools.cache
def benchmark_section(section: str) -> str:
    text = (ROOT / "docs" / "benchmarks.md").read_text()
    match = re.search(rf"^## {re.escape(section)}\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    if not match:
        raise SourceError(f"docs/benchmarks.md has no section '## {section}'")
    return match.group(1)


def _stat(stat: str, values: list[float], what: str) -> float:
    values = [v for v in values if isinstance(v, float) and math.isfinite(v)]
    if not values:
        raise SourceError(f"no value for {what}")
    return float(STATS[stat](values))


@dataclass(frozen=True)
class Csv:
    """A statistic over the rows of docs/results/<stem>.csv at `touches` (None: every row)."""

    stem: str
    column: str
    touches: int | None = 20
    stat: str = "mean"
    split: str | None = None  # only the rows of this split (unseen, real-test); None: all

    def value(self) -> float:
        rows = [r for r in csv_rows(self.stem)
                if (self.touches is None or int(r["touches"]) == self.touches)
                and (self.split is None or r["split"] == self.split)]
        if rows and self.column not in rows[0]:
            raise SourceError(f"docs/results/{self.stem}.csv has no column {self.column}")
        return _stat(self.stat, [r[self.column] for r in rows], self.describe())

    def describe(self) -> str:
        at = "" if self.touches is None else f" at {self.touches} touches"
        of = "" if self.split is None else f" ({self.split} rows)"
        return f"docs/results/{self.stem}.csv: {self.stat} of {self.column}{at}{of}"


@dataclass(frozen=True)
class Bench:
    """Group 1 of `pattern` in docs/benchmarks.md's `## <section>` (first match, or min/max of all)."""

    section: str
    pattern: str
    stat: str = "first"

    def value(self) -> float:
        found = [float(m.group(1))
                 for m in re.finditer(self.pattern, benchmark_section(self.section), re.M)]
        return _stat(self.stat, found, self.describe())

    def describe(self) -> str:
        return f"docs/benchmarks.md, {self.section}: {self.stat} of /{self.pattern}/"


@dataclass(frozen=True)
class Json:
    """A key of a JSON file (dotted; integers index lists: "curve.-1.chamfer_distance")."""

    path: str
    key: str

    def value(self) -> float:
        node = json.loads((ROOT / self.path).read_text())
        for part in self.key.split("."):
            try:
                node = node[int(part)] if isinstance(node, list) else node[part]
            except (KeyError, IndexError, ValueError) as err:
                raise SourceError(f"{self.path} has no {self.key}") from err
        return float(node)

    def describe(self) -> str:
        return f"{self.path}: {self.key}"


@dataclass(frozen=True)
class Printed:
    """A number in what tools/<tool>.py prints: the cell at (row label, column header) of its
    first table that has both, number `index` within the cell; or group 1 of `pattern`."""

    tool: str
    row: str = ""
    column: str = ""
    index: int = 0
    pattern: str = ""

    def value(self) -> float:
        text = printed(self.tool)
        if self.pattern:
            match = re.search(self.pattern, text, re.M)
            if not match:
                raise SourceError(f"{self.describe()}: no match")
            return float(match.group(1))
        for table in tables_in(text):
            header, body = cells(table[0]), [cells(line) for line in table[2:]]
            for row in body:
                if self.column in header and row[0] == self.row:
                    numbers = re.findall(NUMBER, row[header.index(self.column)])
                    if len(numbers) > self.index:
                        return float(numbers[self.index])
        raise SourceError(f"{self.describe()}: no such cell")

    def describe(self) -> str:
        where = f"/{self.pattern}/" if self.pattern else f"row '{self.row}', column '{self.column}'"
        return f"tools/{self.tool}.py prints {where}"


@dataclass(frozen=True)
class Ratio:
    """num / den x scale (scale 100: a percentage)."""

    num: Csv | Bench | Json | Printed
    den: Csv | Bench | Json | Printed
    scale: float = 1.0

    def value(self) -> float:
        return self.scale * self.num.value() / self.den.value()

    def describe(self) -> str:
        times = "" if self.scale == 1 else f" x {self.scale:g}"
        return f"({self.num.describe()}) / ({self.den.describe()}){times}"


Source = Csv | Bench | Json | Printed | Ratio


@dataclass(frozen=True)
class Figure:
    """Quoted numbers: `text` with `{}` for each, and one source per `{}`."""

    doc: str
    text: str
    sources: tuple[Source, ...]


@dataclass(frozen=True)
class Table:
    """What a generator prints (tables, their captions, notes), to appear in `doc` as printed.

    A printed table is found after its caption (the line printed just before it), else after
    `after` (a snippet of the doc), else by its header line.
    """

    doc: str
    generator: str
    make: Callable[[], str] = field(compare=False)
    after: str = ""


def fig(doc: str, text: str, *sources: Source) -> Figure:
    return Figure(doc, text, sources)


# ------------------------------------------------------------------------------------- registry

R, RM, SIM = "README.md", "docs/results.md", "docs/simulator.md"
MAIN = "unseen_cnn_accessible"  # the main table: 30 unseen procedural objects, warm chain
REAL = "real_test_cnn_accessible"  # the 10 real test meshes, shipped prior
DEMO = "bags/mug_1003_20touches.metrics.json"
DRIVER = "bags/mug_1003_driver_20touches.metrics.json"
FIT = "bench_latent_fit.py"
MESH = "bench_meshing.py"
TACTILE = "bench_tactile.py"
FULL_FIT = r"full fit, cpu recipe:\s+([\d.]+) s"
WARM = r"\+1 touch warm start, cpu recipe:\s+([\d.]+) s"
C2F, DENSE = r"coarse-to-fine ([\d.]+) s", r"dense ([\d.]+) s"
SPEEDUP = r"speed-up (\d+)x"


def _baseline(name: str) -> tuple[Source, Source, Source]:
    """CD (2048), F@1% and the CD ratio to DeepSDF's of one baseline at 20 touches."""
    cd = Csv(MAIN, f"{name}_chamfer_distance")
    return cd, Csv(MAIN, f"{name}_fscore_1pct"), Ratio(cd, Csv(MAIN, "chamfer_distance"))


NEXT_REAL = "real_test_realprior_cold_codes3"  # the shipped prior + fit's validation run, real test
NEXT_UNSEEN = "unseen_realprior_cold_codes3"  # the same, unseen procedural objects
BEFORE_REAL = "real_test_shipped_before"  # the procedural prior + warm chain, shipped until then
BEFORE_MAIN = "unseen_shipped_before"  # the same, the main table's 30 unseen objects
CEILING_REAL = "prior_ceiling_real_test"  # tools/prior_ceiling.py: dense-sample fits, no touches


def _next_row(stem: str, label: str) -> Figure:
    """A row of results.md's table of the shipped configuration against the one before: F@1% at
    5/10/20/40 touches and CD30k at 20 touches."""
    return fig(RM, label + " | {} | {} | {} | {} | {} |",
               *(Csv(stem, "fscore_1pct", t) for t in (5, 10, 20, 40)),
               Csv(stem, "chamfer_distance_30k"))


def _curve_row(stem: str, label: str, touches: tuple[int, ...] = (1, 5, 10, 20, 40),
               split: str | None = None) -> Figure:
    """A table row of mean F@1% / CD30k at each touch count (results.md's fit-start studies),
    over one split's rows where a CSV holds two."""
    return fig(RM, label + " |" + " {} / {} |" * len(touches),
               *(src for t in touches for src in (Csv(stem, "fscore_1pct", t, split=split),
                                                   Csv(stem, "chamfer_distance_30k", t,
                                                       split=split))))


FIGURES: tuple[Figure, ...] = (
    # results.md: cold starts held 300 iterations, and chosen by held-out touches
    _curve_row(REAL, "| real test (10), warm chain, shipped"),
    _curve_row("real_test_cold_min300", "| real test (10), warm chain, cold >= 300"),
    _curve_row("unseen12_cold_min300", "| unseen procedural (12), warm chain, cold >= 300"),
    _curve_row(REAL, "| real test (10), shipped: the lowest fit loss"),
    _curve_row("real_test_start_holdout", "| real test (10), the lowest held-out loss"),
    # results.md, the support prior with the shipped prior (session 26)
    _curve_row(REAL, "| shipped, support off"),
    _curve_row("real_test_support", "| support prior on"),
    # results.md, the yaw search at the told placement (session 27)
    _curve_row(REAL, "| known placement, shipped fit"),
    _curve_row("real_test_yaw_search", "| yaw open, told the true placement"),
    # results.md, active touch with the committee of the cold start's other fits
    _curve_row("active_random_unseen", "| random", (5, 10, 20)),
    _curve_row("active_active_unseen_small_pool", "| active, shipped then", (5, 10, 20)),
    _curve_row("active_active_unseen_committee", "| active + committee", (5, 10, 20)),
    _curve_row("active_active_unseen_committee_0.02", "| unseen (12), active + committee 0.02",
               (5, 10, 20)),
    _curve_row("active_random_real_test", "| real test (10), random", (5, 10, 20)),
    _curve_row("active_active_real_test_small_pool", "| real test (10), active, shipped then",
               (5, 10, 20)),
    _curve_row("active_active_real_test_committee_0.02",
               "| real test (10), active + committee 0.02", (5, 10, 20)),
    # results.md, active touch with every touch at a suggestion (session 26)
    _curve_row("active_active_unseen_small_pool", "| unseen (12), active, shipped then (every 3rd random)",
               (5, 10, 20)),
    _curve_row("active_active_unseen_no_random", "| unseen (12), active, no random touch",
               (5, 10, 20)),
    _curve_row("active_active_real_test_small_pool", "| real test (10), active, every 3rd random",
               (5, 10, 20)),
    _curve_row("active_active_real_test_no_random", "| real test (10), active, no random touch",
               (5, 10, 20)),
    # results.md, active touch with the tops pressed from above exempt (session 31)
    _curve_row("active_top_jars_shipped", "| jars, shipped", (5, 10, 20)),
    _curve_row("active_top_jars_top", "| jars, tops exempt", (5, 10, 20)),
    _curve_row("active_top_jars_top_centre", "| jars, tops within 1 cm of the axis exempt",
               (5, 10, 20)),
    _curve_row("active_top_mugs_shipped", "| mugs (2), shipped", (5, 10, 20)),
    _curve_row("active_top_mugs_top_centre", "| mugs (2), tops within 1 cm of the axis exempt",
               (5, 10, 20)),
    # results.md, active touch with the table judged by the sensor's geometry (session 32)
    _curve_row("active_sensor_height_shipped",
               "| mugs, jars, bowls, shipped (min_height_m 0.02)", (5, 10)),
    _curve_row("active_sensor_height", "| mugs, jars, bowls, sensor's clearance 1 mm", (5, 10)),
    _curve_row("active_sensor_height_real_shipped",
               "| real cavities, shipped (min_height_m 0.02)", (5, 10)),
    _curve_row("active_sensor_height_real", "| real cavities, sensor's clearance 1 mm", (5, 10)),
    # ... the rest of seed 0 and seed 1 of the cavities (session 33)
    _curve_row("active_sensor_height_others_shipped",
               "| 22 procedural, shipped (min_height_m 0.02)", (5, 10)),
    _curve_row("active_sensor_height_others", "| 22 procedural, sensor's clearance 1 mm", (5, 10)),
    _curve_row("active_sensor_height_real_others_shipped",
               "| 5 real, shipped (min_height_m 0.02)", (5, 10)),
    _curve_row("active_sensor_height_real_others", "| 5 real, sensor's clearance 1 mm", (5, 10)),
    _curve_row("active_sensor_height_cavities_seed1_shipped",
               "| seed 1, 6 procedural, shipped (min_height_m 0.02)", (5, 10), "unseen"),
    _curve_row("active_sensor_height_cavities_seed1", "| seed 1, 6 procedural, sensor's clearance 1 mm",
               (5, 10), "unseen"),
    _curve_row("active_sensor_height_cavities_seed1_shipped",
               "| seed 1, 5 real, shipped (min_height_m 0.02)", (5, 10), "real-test"),
    _curve_row("active_sensor_height_cavities_seed1", "| seed 1, 5 real, sensor's clearance 1 mm",
               (5, 10), "real-test"),
    # simulator.md: the tactile benchmark (CPU rates of bench_tactile.py's latest run)
    fig(SIM, "| penetration maps, our rasteriser | {} images/s |",
        Bench(TACTILE, r"our rasteriser\s+:.*?([\d.]+) CPU")),
    fig(SIM, "| penetration maps, PyBullet getCameraImage (TinyRenderer) | {} images/s |",
        Bench(TACTILE, r"PyBullet TinyRenderer\s+:.*?([\d.]+) CPU")),
    fig(SIM, "| touches, whole surface (floating) | {} touches/s |",
        Bench(TACTILE, r"whole surface \(floating\)\s+:.*?([\d.]+) CPU")),
    fig(SIM, "| touches, accessible (xarm6, iterated IK) | {} touches/s |",
        Bench(TACTILE, r"accessible \(xarm6 IK\)\s+:.*?([\d.]+) CPU")),
    # results.md: the shipped configuration against the one shipped before and its validation run
    _next_row(BEFORE_REAL, "| real test (10) | procedural prior, warm chain (shipped before)"),
    _next_row(REAL, "| real test (10) | shipped: procedural + real train, cold restarts + 3 codes"),
    _next_row(NEXT_REAL, "| real test (10) | the same, validation run"),
    _next_row(BEFORE_MAIN, "| unseen procedural (30) | procedural prior, warm chain (shipped "
              "before)"),
    _next_row(MAIN, "| unseen procedural (30) | shipped: procedural + real train, cold restarts "
              "+ 3 codes"),
    _next_row(NEXT_UNSEEN, "| unseen procedural (30) | the same, validation run"),
    # README: the demo session and the headline
    fig(R, "after 20 touches F@1% {} and CD30k {}, CD {} with 2048 samples",
        Json(DEMO, "fscore_1pct"), Json(DEMO, "chamfer_distance_30k"),
        Json(DEMO, "chamfer_distance")),
    fig(R, "against {} / {} with the procedural-only prior shipped before",
        Csv("real_test_shipped_before", "fscore_1pct"),
        Csv("real_test_shipped_before", "chamfer_distance_30k")),
    fig(R, "**F@1% {} and CD {} with 30000 samples** (floor {})",
        Csv(MAIN, "fscore_1pct"), Csv(MAIN, "chamfer_distance_30k"), Csv(MAIN, "chamfer_floor_30k")),
    fig(R, "the measure of TouchSDF's tables, CD {} (TouchSDF", Csv(MAIN, "chamfer_distance")),
    fig(R, "the floor at 2048 samples is {})", Csv(MAIN, "chamfer_floor")),
    fig(R, "with a {} s full fit and {} s incremental update",
        Bench(FIT, FULL_FIT), Bench(FIT, WARM)),
    fig(R, "{}x better than the raw touch points, {}x better than their convex hull, {}x better "
        "than the nearest training shape", _baseline("points")[2], _baseline("convex_hull")[2],
        _baseline("nearest_training_shape")[2]),
    fig(R, "it reaches **F@1% {}, CD30k {}**", Csv(REAL, "fscore_1pct"),
        Csv(REAL, "chamfer_distance_30k")),
    fig(R, "bridged session reconstructs as the direct one does (CD30k {}, F@1% {}, against F@1% {}",
        Json(DRIVER, "chamfer_distance_30k"), Json(DRIVER, "fscore_1pct"), Json(DEMO, "fscore_1pct")),
    fig(R, "CD30k {}x on real objects, {}x on procedural ones",
        Printed("placement_table", pattern=r"^\| estimate, told 2 cm / 20 % / any yaw off \| real "
                r"test \|(?: [^|]+ \|){3} ([\d.]+)x"),
        Printed("placement_table", pattern=r"^\| estimate, told 2 cm / 20 % / any yaw off \| "
                r"unseen procedural \|(?: [^|]+ \|){3} ([\d.]+)x")),
    fig(R, "meshes, F@1% {} against {} at 20 touches",
        Printed("active_touch_table", pattern=r"(?s)^real test, shipped prior and fit.*?\| active \| "
                r"F@1% \|(?: [^|]+ \|){3} ([\d.]+) \|"),
        Printed("active_touch_table", pattern=r"(?s)^real test, shipped prior and fit.*?\| random \| "
                r"F@1% \|(?: [^|]+ \|){3} ([\d.]+) \|")),
    fig(R, "recon computes it after every fit ({} s on 2 cores",
        Bench(FIT, r"next touch \(active, information\):\s+([\d.]+) s", "last")),
    # results.md: the main table's 2048-sample CD, floors, prose and baselines
    fig(RM, "mean over the objects: {} at 2048 samples, {} at 10000, {} at 30000. With 2048 samples "
        "the floor is {} % of the 20-touch mean ({})",
        Csv(MAIN, "chamfer_floor"), Csv(MAIN, "chamfer_floor_10k"), Csv(MAIN, "chamfer_floor_30k"),
        Ratio(Csv(MAIN, "chamfer_floor"), Csv(MAIN, "chamfer_distance"), 100),
        Csv(MAIN, "chamfer_distance")),
    fig(RM, "at 30000 it is {} %.",
        Ratio(Csv(MAIN, "chamfer_floor_30k"), Csv(MAIN, "chamfer_distance_30k"), 100)),
    fig(RM, "mean over all 30 objects: {} (1 touch), {} (5), {} (10), {} (20), {} (40)",
        *(Csv(MAIN, "fscore_1pct", t) for t in (1, 5, 10, 20, 40))),
    fig(RM, "nearest training shape (CD {} against {} and F@1% {} against {})",
        Csv(MAIN, "nearest_training_shape_chamfer_distance"), Csv(MAIN, "chamfer_distance"),
        Csv(MAIN, "nearest_training_shape_fscore_1pct"), Csv(MAIN, "fscore_1pct")),
    # results.md: real objects (the tables themselves are in TABLES), placement, noise, driver
    fig(RM, "the shipped prior and fit reach {} and {}, against {} and {} before",
        Csv(REAL, "fscore_1pct"), Csv(REAL, "chamfer_distance_30k"),
        Csv(BEFORE_REAL, "fscore_1pct"), Csv(BEFORE_REAL, "chamfer_distance_30k")),
    fig(RM, "| procedural prior, warm chain (shipped before) | {} | {} / {} | {} / {} |",
        Csv("real_train_shipped", "fscore_1pct"), Csv(BEFORE_REAL, "fscore_1pct"),
        Csv(BEFORE_REAL, "chamfer_distance_30k"), Csv(BEFORE_MAIN, "fscore_1pct"),
        Csv(BEFORE_MAIN, "chamfer_distance_30k")),
    fig(RM, "| procedural prior, one cold fit | - | {} | {} / {} |",
        Csv("real_test_cold_fit", "fscore_1pct"),
        Csv("unseen_cold_fit_shipped_before", "fscore_1pct"),
        Csv("unseen_cold_fit_shipped_before", "chamfer_distance_30k")),
    fig(RM, "| procedural prior, one cold fit + 3 training codes | - | {} / {} | **{}** / **{}** |",
        Csv("real_test_shipped_starts3", "fscore_1pct"),
        Csv("real_test_shipped_starts3", "chamfer_distance_30k"),
        Csv("unseen_shipped_starts3", "fscore_1pct"),
        Csv("unseen_shipped_starts3", "chamfer_distance_30k")),
    fig(R, "touches, the same decoder reaches F@1% {} there",
        Csv(CEILING_REAL, "fscore_1pct", None)),
    fig(RM, "shipped decoder reaches mean F@1% {} and CD30k {} on the real test split",
        Csv(CEILING_REAL, "fscore_1pct", None), Csv(CEILING_REAL, "chamfer_distance_30k", None)),
    fig(RM, "and {} / {} on the 12 unseen procedural objects of the placement and active-touch",
        Csv("prior_ceiling_unseen", "fscore_1pct", None),
        Csv("prior_ceiling_unseen", "chamfer_distance_30k", None)),
    fig(RM, "The nearest training shape alone scores {}: the fit",
        Csv(CEILING_REAL, "nearest_fscore_1pct", None)),
    fig(RM, "on the same touches and fit score {} / {} at 20 touches",
        Csv("real_test_analytic_accessible", "fscore_1pct"),
        Csv("real_test_analytic_accessible", "chamfer_distance_30k")),
    fig(RM, "0 / 0.05 / 0.1 / 0.3 mm) is in [perception.md](perception.md#noisy-images-contact-"
        "segmentation); in short, F@1% stays within 5 % of the clean one up to 0.3 mm on both "
        "paths ({} -> {} CNN, {} -> {} analytic at 0.1 mm), and falls to {} / {} at 0.1 mm",
        Printed("noise_table", "0 mm", "CNN F@1%"), Printed("noise_table", "0.1 mm", "CNN F@1%"),
        Printed("noise_table", "0 mm", "analytic F@1%"),
        Printed("noise_table", "0.1 mm", "analytic F@1%"),
        Printed("noise_table", "0.1 mm, not segmented", "CNN F@1%"),
        Printed("noise_table", "0.1 mm, not segmented", "analytic F@1%")),
    fig(RM, "CD (2048 samples, live mesh) {} against {}, CD30k {}, F@1% {} (bags/*.metrics.json)",
        Json(DRIVER, "curve.-1.chamfer_distance"), Json(DEMO, "curve.-1.chamfer_distance"),
        Json(DRIVER, "chamfer_distance_30k"), Json(DRIVER, "fscore_1pct")),
    # results.md: speed, from docs/benchmarks.md and the main CSV's fit times
    fig(RM, "| {} images/s CPU ({} ms each); PyBullet's TinyRenderer {}/s |",
        Bench(TACTILE, r"our rasteriser\s+:.*?([\d.]+) CPU"),
        Bench(TACTILE, r"our rasteriser\s+:.*?\(([\d.]+) ms"),
        Bench(TACTILE, r"PyBullet TinyRenderer\s+:.*?([\d.]+) CPU")),
    fig(RM, "| {} touches/s CPU ({} ms each) with the xarm6's IK; {}/s floating |",
        Bench(TACTILE, r"accessible \(xarm6 IK\)\s+:.*?([\d.]+) CPU"),
        Bench(TACTILE, r"accessible \(xarm6 IK\)\s+:.*?\(([\d.]+) ms"),
        Bench(TACTILE, r"whole surface \(floating\)\s+:.*?([\d.]+) CPU")),
    fig(RM, "| CNN patch per contact | 2.5-{} ms (batch 1",
        Bench("bench_perception.py", r"^cnn\s+([\d.]+)", "first")),
    fig(RM, "| full latent fit, 20 touches | {}-{} s (180 iterations",
        Bench(FIT, FULL_FIT, "min"), Bench(FIT, FULL_FIT, "max")),
    fig(RM, "| incremental update (+1 touch, warm start) | {}-{} s |",
        Bench(FIT, WARM, "min"), Bench(FIT, WARM, "max")),
    fig(RM, "20 touches | {} s ({}x the known {} s) |",
        Bench(FIT, r"placement estimate \(told .*?:\s+([\d.]+) s full fit", "last"),
        Bench(FIT, r"goal: estimate full fit .*? = ([\d.]+)x", "last"),
        Bench(FIT, r"placement known \(true .*?:\s+([\d.]+) s full fit", "last")),
    fig(RM, "a 20-touch fit | {} s ({}x the +1 touch fit beside it)",
        Bench(FIT, r"next touch \(active, information\):\s+([\d.]+) s", "last"),
        Bench(FIT, r"goal: decision \(information\) .*? = ([\d.]+)x", "last")),
    fig(RM, "| fit at 20 touches in the evaluation (warm + cold restart with 3 training codes) | {} s "
        "mean, {} s max over 30 objects |",
        Csv(MAIN, "fit_time_s"), Csv(MAIN, "fit_time_s", stat="max")),
    fig(RM, "| {}-{} s vs {}-{} s, {}-{}x in docs/benchmarks.md, identical meshes |",
        Bench(MESH, C2F, "min"), Bench(MESH, C2F, "max"), Bench(MESH, DENSE, "min"),
        Bench(MESH, DENSE, "max"), Bench(MESH, SPEEDUP, "min"), Bench(MESH, SPEEDUP, "max")),
    fig(RM, "the paper's fixed recipe takes {} s for the same CD as our {} s recipe ({}x)",
        Bench(FIT, r"full fit, paper recipe:\s+([\d.]+) s"), Bench(FIT, FULL_FIT),
        Bench(FIT, r"cpu recipe vs paper recipe: ([\d.]+)x")),
    fig(RM, "bag_record as processes over DDS): CD30k {} and F@1% {} after 20 touches, CD {}",
        Json(DEMO, "chamfer_distance_30k"), Json(DEMO, "fscore_1pct"),
        Json(DEMO, "chamfer_distance")),
    fig(RM, "(live updates after touches {}, {}, {} and {})",
        *(Json(DEMO, f"curve.{i}.touches") for i in range(4))),
)


def _summarise(metric: str) -> str:
    """evaluate.summarise over the main CSV (the generator of the main tables)."""
    from touchsdf_bringup.evaluate import summarise

    rows = [dict(r, touches=int(r["touches"])) for r in csv_rows(MAIN)]
    return summarise(rows, metric)


TABLES: tuple[Table, ...] = (
    Table(RM, "touchsdf_bringup.evaluate.summarise(docs/results/unseen_cnn_accessible.csv, CD30k)",
          lambda: _summarise("chamfer_distance_30k"), after="The headline, **CD with 30000 samples**"),
    Table(RM, "touchsdf_bringup.evaluate.summarise(docs/results/unseen_cnn_accessible.csv, F@1%)",
          lambda: _summarise("fscore_1pct"), after="**F@1%** (30000 samples):"),
    Table(RM, "tools/real_object_tables.py", lambda: printed("real_object_tables")),
    Table(RM, "tools/protocol_tables.py", lambda: printed("protocol_tables")),
    Table(RM, "tools/active_touch_table.py", lambda: printed("active_touch_table")),
    Table(RM, "tools/placement_table.py", lambda: printed("placement_table")),
    Table("docs/perception.md", "tools/noise_table.py", lambda: printed("noise_table")),
)


# ------------------------------------------------------------------------------------ checking


@dataclass
class Finding:
    """One difference: what to tell, and (where known) the doc span to replace and with what."""

    doc: str
    message: str
    span: tuple[int, int] | None = None
    replacement: str = ""


def pattern_of(text: str, group: str = NUMBER) -> str:
    """Regex for a doc snippet: literal text, any whitespace run for a space, `group` for `{}`."""
    def literal(part: str) -> str:
        words = re.split(r"\s+", part)
        return r"\s+".join(re.escape(w) for w in words)

    return group.join(literal(p) for p in text.split("{}"))


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def tables_in(text: str) -> list[list[str]]:
    """The markdown tables of a text, each as its lines."""
    out, current = [], []
    for line in [*text.splitlines(), ""]:
        if line.lstrip().startswith("|"):
            current.append(line.strip())
        elif current:
            out.append(current)
            current = []
    return out


def formatted(value: float, quoted: str) -> str:
    """value with as many decimals as the quoted number shows."""
    decimals = len(quoted.partition(".")[2])
    return f"{value:.{decimals}f}"


def check_figure(figure: Figure, text: str) -> list[Finding]:
    """Findings for one registry entry against the doc's text."""
    n = figure.text.count("{}")
    if n != len(figure.sources):
        return [Finding(figure.doc, f"registry: '{figure.text}' has {n} {{}} but "
                                    f"{len(figure.sources)} sources")]
    matches = list(re.finditer(pattern_of(figure.text), text))
    if len(matches) != 1:
        where = "not found" if not matches else f"found {len(matches)} times (lengthen the text)"
        return [Finding(figure.doc, f"'{figure.text}' {where}: edit the doc or the registry "
                                    "entry in tools/doc_figures.py")]
    out = []
    for i, source in enumerate(figure.sources):
        quoted = matches[0].group(i + 1)
        try:
            value = source.value()
        except (SourceError, OSError) as err:
            out.append(Finding(figure.doc, f"'{figure.text}' #{i + 1} ({quoted}): source: {err}"))
            continue
        if formatted(value, quoted) != quoted:
            out.append(Finding(
                figure.doc, f"quotes {quoted} in '{figure.text}' (number {i + 1}), but "
                f"{source.describe()} gives {formatted(value, quoted)} ({value:.6g})",
                matches[0].span(i + 1), formatted(value, quoted)))
    return out


def _line_spans(text: str) -> list[tuple[int, int]]:
    spans, start = [], 0
    for line in text.splitlines(keepends=True):
        spans.append((start, start + len(line.rstrip("\n"))))
        start += len(line)
    return spans


def _table_at(text: str, offset: int) -> tuple[int, int, list[str]] | None:
    """The first markdown table starting at or after offset: its span and lines."""
    spans = [s for s in _line_spans(text) if s[1] >= offset]
    rows: list[tuple[int, int]] = []
    for start, end in spans:
        if text[start:end].lstrip().startswith("|"):
            rows.append((start, end))
        elif rows:
            break
    if not rows:
        return None
    return rows[0][0], rows[-1][1], [text[s:e].strip() for s, e in rows]


def _printed_items(out: str) -> list[tuple[str, list[str]]]:
    """A generator's output as ("line", [text]) and ("table", lines) items, blank lines dropped."""
    items: list[tuple[str, list[str]]] = []
    for line in out.splitlines():
        line = line.strip()
        if line.startswith("|") and items and items[-1][0] == "table" and items[-1][1][-1] != "":
            items[-1][1].append(line)
        elif line.startswith("|"):
            items.append(("table", [line]))
        elif line:
            items.append(("line", [line]))
        elif items and items[-1][0] == "table":
            items[-1][1].append("")  # a blank line ends the table
    return [(kind, [x for x in lines if x]) for kind, lines in items]


def check_table(table: Table, text: str) -> list[Finding]:
    """Findings for one generator's printed output against the doc.

    Every printed line must be in the doc, except a caption without digits (the doc may word it
    otherwise: its table is then found by its header); every table must equal the doc's.
    """
    try:
        items = _printed_items(table.make())
    except (SourceError, OSError) as err:
        return [Finding(table.doc, f"{table.generator}: {err}")]
    findings: list[Finding] = []
    for k, (kind, lines) in enumerate(items):
        if kind == "table":
            before = items[k - 1] if k else None
            caption = before[1][0] if before and before[0] == "line" else ""
            if caption and not re.search(pattern_of(caption), text):
                caption = ""
            findings += _compare_table(table, text, lines, caption or (table.after if k == 0 else ""))
            continue
        line = lines[0]
        is_caption = k + 1 < len(items) and items[k + 1][0] == "table"
        if re.search(pattern_of(line), text) or (is_caption and not re.search(r"\d", line)):
            continue
        close = difflib.get_close_matches(line, text.splitlines(), n=1, cutoff=0.75)
        span = None
        if close and text.count(close[0]) == 1:
            start = text.index(close[0])
            span = (start, start + len(close[0]))
        findings.append(Finding(table.doc, f"{table.generator} prints '{line}', not in the doc"
                                + (f" (closest: '{close[0]}')" if close else ""), span, line))
    return findings


def _compare_table(table: Table, text: str, block: list[str], caption: str) -> list[Finding]:
    if caption:
        found = list(re.finditer(pattern_of(caption), text))
        if len(found) != 1:
            return [Finding(table.doc, f"{table.generator}: the table after '{caption}' cannot be "
                                       f"placed ('{caption}' is in the doc {len(found)} times)")]
        located = _table_at(text, found[0].end())
    else:
        headers = [m.start() for m in re.finditer(re.escape(block[0]), text)]
        located = _table_at(text, headers[0]) if len(headers) == 1 else None
    if located is None:
        return [Finding(table.doc, f"{table.generator}: no table {block[0]} in the doc")]
    start, end, doc_lines = located
    if doc_lines == block:
        return []
    differ = [f"  doc:  {d}\n  made: {m}" for d, m in zip(doc_lines, block, strict=False) if d != m]
    if len(doc_lines) != len(block):
        differ.append(f"  the doc's table has {len(doc_lines)} lines, the generator's {len(block)}")
    where = f"after '{caption}'" if caption else f"with header {block[0]}"
    return [Finding(table.doc, f"table {where} differs from {table.generator}:\n" + "\n".join(differ),
                    (start, end), "\n".join(block))]


def check(docs_root: Path = ROOT) -> list[Finding]:
    """Every finding of FIGURES and TABLES against the docs under docs_root."""
    texts: dict[str, str] = {}
    findings: list[Finding] = []
    for item in (*FIGURES, *TABLES):
        if item.doc not in texts:
            texts[item.doc] = (docs_root / item.doc).read_text()
        checker = check_figure if isinstance(item, Figure) else check_table
        findings += checker(item, texts[item.doc])
    return findings


def write(findings: list[Finding], docs_root: Path = ROOT) -> int:
    """Apply the findings that carry a replacement; the number applied."""
    applied = 0
    for doc in {f.doc for f in findings}:
        mine = sorted({f.span: f for f in findings if f.doc == doc and f.span}.values(),
                      key=lambda f: f.span[0], reverse=True)
        path = docs_root / doc
        text = path.read_text()
        limit = len(text) + 1
        for f in mine:  # from the end, so earlier spans stay valid; overlapping ones are skipped
            if f.span[1] > limit:
                continue
            text = text[:f.span[0]] + f.replacement + text[f.span[1]:]
            limit = f.span[0]
            applied += 1
        path.write_text(text)
    return applied


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the quoted values that differ")
    args = parser.parse_args(argv)
    findings = check()
    if args.write and findings:
        applied = write(findings)
        findings = check()
        print(f"rewrote {applied} figures or tables; reread the prose around them")
    count = sum(len(f.sources) for f in FIGURES)
    for f in findings:
        print(f"{f.doc}: {f.message}")
    print(f"{len(FIGURES)} quoted texts ({count} figures) and {len(TABLES)} generated tables: "
          + ("all agree" if not findings else f"{len(findings)} differences"))
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
