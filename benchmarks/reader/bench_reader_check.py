"""What the reader's whole-file check costs on a 50-scene shard: the first use of a shard in a
process (`Dataset._shard`: columns decoded and validated) with and without the sha256 of the
file against the digest the dataset was opened with.

    .venv/bin/python benchmarks/reader/bench_reader_check.py DATASET [--rows 6800] [--json FILE]

The shard is DATASET's own crop rows repeated to `--rows` (about 200 MB for 6,800 rows),
written as the pipeline writes shards. The two variants alternate, best of 3 each, 3 rounds.

Last result: benchmarks/results/bench_reader_check-2026-12-17.json.
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import best, repeated_crops, report, shard_parser  # noqa: E402


def main(argv=None) -> dict:
    args = shard_parser(__doc__).parse_args(argv)
    import pyarrow.parquet as pq

    from scenegen.dataset import validate_columns
    from scenegen.store import parquet
    from scenegen.store.hashing import sha256_file
    from scenegen.store.manifest import file_problem

    table = repeated_crops(args.dataset, args.rows)
    path = Path(tempfile.mkdtemp(prefix="scenegen-bench-reader-")) / "shard-00000.parquet"
    pq.write_table(table, path, compression="zstd", row_group_size=64, write_page_checksum=True)
    want = {"bytes": path.stat().st_size, "sha256": sha256_file(path)}

    def first_use(check: bool) -> None:
        if check:
            problem, _ = file_problem(path, want)
            assert problem is None, problem
        validate_columns(path, parquet.columns(path))

    fig = {"rows": args.rows, "bytes": want["bytes"], "checked_s": [], "unchecked_s": []}
    for _ in range(3):
        for v in ("checked", "unchecked"):
            fig[f"{v}_s"].append(round(best(lambda v=v: first_use(v == "checked")), 3))
    fig["checked_s"], fig["unchecked_s"] = min(fig["checked_s"]), min(fig["unchecked_s"])
    fig["ratio"] = round(fig["checked_s"] / fig["unchecked_s"], 3)
    print(f"{args.rows} rows, {want['bytes'] / 1e6:.1f} MB: first use of the shard "
          f"{fig['checked_s']:.3f} s with the sha256 check, {fig['unchecked_s']:.3f} s without "
          f"({fig['ratio']:.2f}x)")
    return report(fig, args.json)


if __name__ == "__main__":
    main()
