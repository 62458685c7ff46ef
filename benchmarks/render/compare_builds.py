#!/usr/bin/env python
"""Two builds compared table by table, for checking that a change leaves the output alone.

    python benchmarks/render/compare_builds.py BEFORE AFTER

Every Parquet file of BEFORE (crops/, scenes/, frames/ shards, models.parquet, views.parquet,
depth_views/) is read beside AFTER's: same columns, same rows, equal values, equal file
metadata, and whether the bytes are identical. The seconds a build measures (scenes' render_s
and crop_s, physics.wall_s inside the spec and physics JSON) are reported apart: they differ
between two runs of one commit. Exit 1 when anything else differs.

Last result: none committed (run it with --json FILE to keep one).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pyarrow.parquet as pq

TIMING = {"render_s", "crop_s"}


def _untimed(table, col: str) -> list:
    if col not in ("spec", "physics"):
        return table[col].to_pylist()
    out = []
    for v in table[col].to_pylist():
        d = json.loads(v)
        d.get("physics", d).pop("wall_s", None)
        out.append(d)
    return out


def compare(a: Path, b: Path) -> int:
    bad = 0
    for rel in sorted(p.relative_to(a) for p in a.rglob("*.parquet")):
        fa, fb = a / rel, b / rel
        if not fb.exists():
            print(f"{rel}: missing in {b}")
            bad += 1
            continue
        ta, tb = pq.read_table(fa), pq.read_table(fb)
        if ta.column_names != tb.column_names or ta.num_rows != tb.num_rows:
            print(f"{rel}: {ta.num_rows} x {ta.column_names} against {tb.num_rows} x {tb.column_names}")
            bad += 1
            continue
        diff = [c for c in ta.column_names if not ta[c].equals(tb[c])]
        timing = [c for c in diff if c in TIMING]
        other = [c for c in diff if c not in TIMING and _untimed(ta, c) != _untimed(tb, c)]
        same_meta = pq.read_schema(fa).metadata == pq.read_schema(fb).metadata
        same_bytes = fa.read_bytes() == fb.read_bytes()
        verdict = ("bytes identical" if same_bytes else
                   "values differ in: " + ", ".join(other) if other else "values equal")
        print(f"{rel}: {ta.num_rows} rows, {len(ta.column_names)} columns; {verdict}"
              f"{'; seconds differ: ' + ', '.join(timing) if timing and not other else ''}"
              f"{'' if same_meta else '; FILE METADATA DIFFERS'}")
        bad += bool(other) + (not same_meta)
    print(f"{bad} difference(s) beyond measured seconds")
    return bad


if __name__ == "__main__":
    sys.exit(1 if compare(Path(sys.argv[1]), Path(sys.argv[2])) else 0)
