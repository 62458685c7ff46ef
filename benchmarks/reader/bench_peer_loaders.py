"""scenegen's batch loader against its peers' own DataLoaders, side by side in one run, on
the same build: samples per second through a torch DataLoader with 0, 1 and 2 workers
(fork), after the first batch, and the seconds to the first batch.

    python benchmarks/reader/bench_peer_loaders.py [--scenes 10] [--seconds 8]
        [--peer-python .venv-peers/bin/python] [--json FILE]

1. The demo parts built once into a temporary folder at `preview` with whole frames kept
   (`--set output.frames=true`: `export webdataset` writes frames), then
   `scenegen export hf` and `scenegen export webdataset --per-shard 8` of it.
2. Rows, in alternating order, twice (the median is printed):
   - scenegen: `scenegen.dataset.loader.loader(ds, 256)` over the build's crops (every
     column: the three images decoded, the labels as tensors);
   - HF datasets: `load_dataset(the hf export)["train"]` of every split, `.with_format(
     "torch")`, `DataLoader(batch_size=256)`: the same crops, PNG cells decoded by PIL;
   - webdataset: `wds.WebDataset(the tars).decode("rgb8")`, batched 16 in the pipeline
     (`.batched(16)`, `batch_size=None`), as its docs advise: one sample is a whole
     frame (JPEG rgb, 16-bit PNG depth, the JSON labels), so its rate is also given in the
     crops those frames hold (the dataset's crops per frame).
   The peers run in `--peer-python` (a venv with torch, `datasets` and `webdataset`:
   `make peers-venv` makes .venv-peers; `datasets` needs numpy 2, which bpy refuses), the
   scenegen rows in this one.

The folder (about 60 MB for 10 scenes) is removed at the end.

Last result: benchmarks/results/peer-loaders-2026-12-25.json.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402
from bench_dataloader import loader_rate  # noqa: E402 (scenegen's loader, batches of 256)

ROOT = Path(__file__).resolve().parents[2]

# what runs in the peer venv: one row, its rate and first batch as JSON on the last line
PEER = r'''
import json, sys, time
import torch
spec = json.loads(sys.argv[1])
kind, path, workers, seconds = spec["kind"], spec["path"], spec["workers"], spec["seconds"]
ctx = {"multiprocessing_context": "fork"} if workers else {}
if kind == "hf":
    import datasets
    d = datasets.load_dataset(path)
    ds = datasets.concatenate_datasets([d[s] for s in d]).with_format("torch")
    dl = torch.utils.data.DataLoader(ds, batch_size=256, shuffle=True, num_workers=workers,
                                     persistent_workers=bool(workers), **ctx)
    size = lambda b: len(b["sample_id"])
else:
    import glob
    import webdataset as wds
    tars = sorted(glob.glob(path + "/shard-*.tar"))
    ds = (wds.WebDataset(tars, shardshuffle=False, empty_check=False)
          .decode("rgb8").batched(16, partial=True))
    dl = wds.WebLoader(ds, batch_size=None, num_workers=workers,
                       persistent_workers=bool(workers), **ctx)
    size = lambda b: len(b["__key__"])
t0 = time.perf_counter()
n, first, t1 = 0, None, None
done = False
while not done:
    for b in dl:
        if first is None:
            first, t1 = time.perf_counter() - t0, time.perf_counter()
            continue
        n += size(b)
        if time.perf_counter() - t1 >= seconds:
            done = True
            break
print(json.dumps({"rate": n / (time.perf_counter() - t1), "first": first}))
'''


def peer_rate(python: str, kind: str, path: Path, workers: int, seconds: float
              ) -> tuple[float, float]:
    spec = json.dumps({"kind": kind, "path": str(path), "workers": workers, "seconds": seconds})
    res = subprocess.run([python, "-c", PEER, spec], capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"{kind} ({workers} workers) failed in {python}:\n{res.stderr[-2000:]}")
    got = json.loads(res.stdout.strip().splitlines()[-1])
    return got["rate"], got["first"]


def _scenegen(*argv) -> None:
    subprocess.run([sys.executable, "-m", "scenegen", *map(str, argv)], check=True,
                   stdout=subprocess.DEVNULL, cwd=ROOT)


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--peer-python", default=str(ROOT / ".venv-peers" / "bin" / "python"))
    args = ap.parse_args(argv)
    if not Path(args.peer_python).exists():
        sys.exit(f"no {args.peer_python}: make peers-venv (torch, datasets, webdataset)")
    import scenegen.dataset

    tmp = Path(tempfile.mkdtemp(prefix="scenegen-peers-"))
    try:
        out = tmp / "ds"
        _scenegen("build", "--scenes", args.scenes, "--preset", "preview", "--shard-size", 5,
                  "--out", out, "--set", "output.frames=true")
        _scenegen("export", "hf", out, tmp / "hf")
        _scenegen("export", "webdataset", out, tmp / "wds", "--per-shard", 8)
        crops = len(scenegen.dataset.open(out))
        frames = len(json.loads((tmp / "wds" / "key_to_shard.json").read_text()))
        rows = {f"{who}, {w} worker{'s' if w != 1 else ''}": (who, w)
                for who in ("scenegen", "hf datasets", "webdataset") for w in (0, 1, 2)}
        got: dict = {k: [] for k in rows}
        for rep in range(2):
            for name in (list(rows) if rep % 2 == 0 else list(rows)[::-1]):
                who, w = rows[name]
                if who == "scenegen":
                    r = loader_rate(str(out), w, "fork", 256, args.seconds)
                else:
                    kind, path = ("hf", tmp / "hf") if who == "hf datasets" else ("wds", tmp / "wds")
                    r = peer_rate(args.peer_python, kind, path, w, args.seconds)
                got[name].append(r)
                print(f"  {name}: {r[0]:.0f} samples/s, first batch {r[1]:.2f} s", flush=True)
        size_mb = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file()) / 1e6
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    figures = {"scenes": args.scenes, "crops": crops, "frames": frames,
               "crops_per_frame": round(crops / frames, 2), "seconds": args.seconds,
               "folder_mb_removed": round(size_mb, 1),
               "samples_per_s": {k: round(float(np.median([x[0] for x in v])))
                                 for k, v in got.items()},
               "first_batch_s": {k: round(float(np.median([x[1] for x in v])), 2)
                                 for k, v in got.items()}}
    figures["webdataset_crops_per_s"] = {
        k: round(v * crops / frames) for k, v in figures["samples_per_s"].items()
        if k.startswith("webdataset")}
    for k in rows:
        extra = (f" ({figures['webdataset_crops_per_s'][k]} crops/s: frames hold "
                 f"{figures['crops_per_frame']} crops)" if k.startswith("webdataset") else "")
        print(f"{k:26s} {figures['samples_per_s'][k]:7d} samples/s{extra}, first batch "
              f"{figures['first_batch_s'][k]:.2f} s")
    report(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
