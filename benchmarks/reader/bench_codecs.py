"""Crop image codecs side by side: bytes per sample and decode speed, on a built dataset.

    .venv/bin/python benchmarks/reader/bench_codecs.py OUT [--json FILE]

Re-encodes the crops of OUT (RGB, visible mask, depth) with each codec into a Parquet file
(64-row groups) and measures file bytes per sample, per-row decode rate and whole-column
(batch) decode rate, in one run.

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("out", help="a built dataset folder")
    args = ap.parse_args(argv)
    import cv2
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    from scenegen import dataset

    ds = dataset.open(args.out)
    n = len(ds)
    samples = [ds[i] for i in range(n)]
    S = samples[0]["rgb"].shape[0]

    def png(level):
        def enc(s):
            return [cv2.imencode(".png", cv2.cvtColor(s["rgb"], cv2.COLOR_RGB2BGR),
                                 [cv2.IMWRITE_PNG_COMPRESSION, level])[1].tobytes(),
                    cv2.imencode(".png", s["mask"].astype(np.uint8) * 255,
                                 [cv2.IMWRITE_PNG_COMPRESSION, level])[1].tobytes(),
                    cv2.imencode(".png", np.rint(s["depth"] * 1e4).astype(np.uint16),
                                 [cv2.IMWRITE_PNG_COMPRESSION, level])[1].tobytes()]

        def dec_row(r):
            cv2.imdecode(np.frombuffer(r[0], np.uint8), cv2.IMREAD_COLOR)
            cv2.imdecode(np.frombuffer(r[1], np.uint8), cv2.IMREAD_GRAYSCALE)
            cv2.imdecode(np.frombuffer(r[2], np.uint8), cv2.IMREAD_UNCHANGED)
        return enc, dec_row, None

    def raw():
        def enc(s):
            return [s["rgb"].tobytes(), np.packbits(s["mask"]).tobytes(),
                    np.rint(s["depth"] * 1e4).astype("<u2").tobytes()]

        def dec_row(r):
            np.frombuffer(r[0], np.uint8).reshape(S, S, 3)
            np.unpackbits(np.frombuffer(r[1], np.uint8))[: S * S].reshape(S, S)
            np.frombuffer(r[2], "<u2").reshape(S, S)

        def dec_col(cols):  # whole columns at once: one buffer each
            for c, shape, dt in ((cols[0], (-1, S, S, 3), np.uint8), (cols[2], (-1, S, S), "<u2")):
                buf = c.combine_chunks().buffers()[2]
                np.frombuffer(buf, dt).reshape(shape)
            b = cols[1].combine_chunks().buffers()[2]
            np.unpackbits(np.frombuffer(b, np.uint8).reshape(len(cols[1]), -1), axis=1)
        return enc, dec_row, dec_col

    codecs = {"png_level0+zstd": (png(0), "zstd"), "png_level1+zstd": (png(1), "zstd"),
              "png_level1+none": (png(1), "none"), "raw+zstd": (raw(), "zstd"),
              "raw+lz4": (raw(), "lz4"), "raw+none": (raw(), "none")}
    tmp = Path(tempfile.mkdtemp())
    results = {}
    for name, ((enc, dec_row, dec_col), comp) in codecs.items():
        rows = [enc(s) for s in samples]
        table = pa.table({k: pa.array([r[i] for r in rows], pa.binary())
                          for i, k in enumerate(("rgb", "mask", "depth"))})
        path = tmp / f"{name}.parquet"
        pq.write_table(table, path, compression=comp, row_group_size=64)
        with timer() as t_read:
            back = pq.read_table(path)
        cols = [back.column(k) for k in ("rgb", "mask", "depth")]
        pyrows = list(zip(*(c.to_pylist() for c in cols)))
        with timer() as t_row:
            for r in pyrows:
                dec_row(r)
        res = {"bytes_per_sample": path.stat().st_size / n,
               "read_s_per_1k": 1000 * t_read() / n,
               "row_decode_per_s": n / t_row()}
        if dec_col is not None:
            with timer() as t_col:
                dec_col(cols)
            res["column_decode_per_s"] = n / t_col()
        results[name] = res
        print(f"{name:<17} {res['bytes_per_sample']:>8.0f} B/sample  read {res['read_s_per_1k'] * 1000:>6.1f}"
              f" ms/1k  row decode {res['row_decode_per_s']:>8.0f}/s"
              + (f"  column decode {res['column_decode_per_s']:>9.0f}/s" if dec_col else ""))
    return report({"samples": n, "crop_px": S, "codecs": results}, args.json)


if __name__ == "__main__":
    main()
