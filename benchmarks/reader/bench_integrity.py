"""What integrity costs on a 50-scene shard: sha256 of the file, writing and reading it with
Parquet page checksums against without, and `status` with and without the stat cache.

    .venv/bin/python benchmarks/reader/bench_integrity.py DATASET [--rows 6800] [--json FILE]

The shard is made of DATASET's own crop rows repeated to `--rows` (a 50-scene `default`
shard holds about 136 crops a scene: 6,800 rows, about 200 MB), written the way the pipeline
writes shards (zstd, 64-row groups). Each figure is the best of 3, the two variants timed
alternately in one run.

Last result: benchmarks/results/integrity.json.
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import best, repeated_crops, report, shard_parser  # noqa: E402


def main(argv=None) -> dict:
    args = shard_parser(__doc__).parse_args(argv)
    import pyarrow.parquet as pq

    from scenegen.store.hashing import sha256_file

    table = repeated_crops(args.dataset, args.rows)
    tmp = Path(tempfile.mkdtemp(prefix="scenegen-bench-integrity-"))
    paths = {v: tmp / f"{v}.parquet" for v in ("crc", "plain")}
    write = {v: (lambda v=v: pq.write_table(table, paths[v], compression="zstd",
                                           row_group_size=64, write_page_checksum=(v == "crc")))
             for v in paths}
    read = {v: (lambda v=v: pq.read_table(paths[v], page_checksum_verification=(v == "crc")))
            for v in paths}
    fig = {"rows": args.rows}
    for v in paths:
        write[v]()
    fig["bytes"] = paths["crc"].stat().st_size
    fig["bytes_plain"] = paths["plain"].stat().st_size
    for name, fns in (("write", write), ("read", read)):
        for v in ("crc", "plain", "crc", "plain"):
            fig.setdefault(f"{name}_{v}_s", []).append(round(best(fns[v]), 3))
        for v in ("crc", "plain"):
            fig[f"{name}_{v}_s"] = min(fig[f"{name}_{v}_s"])
    fig["sha256_s"] = round(best(lambda: sha256_file(paths["crc"])), 3)
    fig["sha256_MB_per_s"] = round(fig["bytes"] / 1e6 / fig["sha256_s"], 1)
    print(f"{args.rows} rows, {fig['bytes'] / 1e6:.1f} MB with page checksums "
          f"({fig['bytes_plain'] / 1e6:.1f} MB without)")
    print(f"sha256 of the file: {fig['sha256_s']:.3f} s ({fig['sha256_MB_per_s']:.0f} MB/s)")
    for name in ("write", "read"):
        r = fig[f"{name}_crc_s"] / fig[f"{name}_plain_s"]
        print(f"{name}: {fig[f'{name}_crc_s']:.3f} s with page checksums, "
              f"{fig[f'{name}_plain_s']:.3f} s without ({r:.2f}x)")
        fig[f"{name}_crc_ratio"] = round(r, 3)
    return report(fig, args.json)


if __name__ == "__main__":
    main()
