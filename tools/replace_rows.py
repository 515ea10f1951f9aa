#!/usr/bin/env python3
"""Replace some runs' rows of a results table with a rerun of those runs.

When one object's data changes (a mended mesh), every table holding it is stale in that
object's rows only; rerunning the whole table costs hours on 2 cores. This splices a rerun of
the changed objects (the same evaluate command restricted to them, tools/regenerate_results.sh
with REDO_OBJECTS) into the committed table: each new row replaces the row of the same run
(object, seed, touches, pose, strategy, placement) and must find exactly one; the rerun must
have every column of the table (columns a newer evaluate adds are appended, blank in the other
rows). The table keeps its order; say in the text which rows were rerun, and on what.

    python tools/replace_rows.py --rows runs/placement/known_redo/results.csv \\
        --into docs/results/placement_known.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

# what names a run in evaluate's rows (evaluate.py writes one row per run and touch count)
RUN_KEY = ("object", "seed", "touches", "mode", "rotation_axis", "rotation_deg", "strategy",
           "placement", "placement_error")


def _read(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def replace_rows(rows_path: Path, table_path: Path) -> int:
    """Splice ``rows_path``'s rows into ``table_path`` in place; returns the rows replaced."""
    new_fields, new_rows = _read(rows_path)
    fields, rows = _read(table_path)
    if not new_rows:
        raise ValueError(f"{rows_path} holds no rows")
    missing = [f for f in fields if f not in new_fields]
    if missing:
        raise ValueError(f"{rows_path} lacks columns of {table_path}: {', '.join(missing)}")
    # the run key of the table's own columns: a key column only the rerun has (a newer
    # evaluate's, say `strategy` before active touch) is blank in the old rows, and all old
    # runs were of its one former kind
    key_fields = [k for k in RUN_KEY if k in fields]
    fields += [f for f in new_fields if f not in fields]  # a newer evaluate's: blank before
    index: dict[tuple, list[int]] = {}
    for i, row in enumerate(rows):
        index.setdefault(tuple(row[k] for k in key_fields), []).append(i)
    for row in new_rows:
        key = tuple(row[k] for k in key_fields)
        where = index.get(key, [])
        if len(where) != 1:
            named = ", ".join(f"{k}={v}" for k, v in zip(key_fields, key, strict=True))
            raise ValueError(f"{len(where)} rows of {table_path} match the run {named} "
                             "(need exactly one)")
        rows[where[0]] = row
    with open(table_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(rows)
    return len(new_rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rows", type=Path, required=True, help="results.csv of the rerun")
    parser.add_argument("--into", type=Path, required=True, help="the table to update")
    args = parser.parse_args(argv)
    try:
        n = replace_rows(args.rows, args.into)
    except (OSError, ValueError) as err:
        print(f"replace_rows: error: {err}", file=sys.stderr)
        return 1
    print(f"replace_rows: {n} rows of {args.into} replaced from {args.rows}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
