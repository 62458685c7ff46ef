"""What the benchmarks share: a command line with --json, a demo catalog, RSS, a timer.

Every benchmark is `python benchmarks/FOLDER/NAME.py [options] [--json FILE]`: it prints a few
lines for a person and, with --json, writes every figure it measured for scripts.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout


def parser(doc: str) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    ap.add_argument("--json", type=Path, help="write the measured figures to this file")
    return ap


def best(fn, n: int = 3) -> float:
    """The fastest of n runs of fn(), seconds."""
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def shard_parser(doc: str) -> argparse.ArgumentParser:
    """`parser` with DATASET and --rows: a benchmark over a shard of DATASET's crops repeated
    to --rows (6,800: a 50-scene `default` shard)."""
    ap = parser(doc)
    ap.add_argument("dataset")
    ap.add_argument("--rows", type=int, default=6800)
    return ap


def repeated_crops(dataset: str | Path, rows: int):
    """DATASET's crop rows repeated to `rows` (an Arrow table): a full-size shard's bytes."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    src = sorted(Path(dataset, "crops").glob("shard-*.parquet"))
    table = pa.concat_tables([pq.read_table(p) for p in src])
    return pa.concat_tables([table] * -(-rows // table.num_rows)).slice(0, rows)


def spread(values: list[float]) -> dict:
    """Median and range of a figure over a benchmark's rounds."""
    import statistics

    return {"median": round(statistics.median(values), 3), "min": round(min(values), 3),
            "max": round(max(values), 3), "runs": [round(v, 3) for v in values]}


def gpus_of(device: str, chosen: str | None = None) -> list[str]:
    """The names of the GPUs a build on `device` renders on: every one Cycles lists for it,
    or `chosen` of them ("0,2", what `build --gpus` takes)."""
    from scenegen.pipeline.local import check_device
    from scenegen.render.devices import parse_gpus

    names = check_device(device)[device]
    return [names[g] for g in parse_gpus(chosen)] if chosen else names


def report(results: dict, json_path: Path | None) -> dict:
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
        print(f"figures: {json_path}")
    return results


@dataclass
class DemoParts:
    """The bundled demo parts ingested into `out`: the usable records, by id, and their
    mesh files (what a renderer and the physics take)."""
    out: Path
    ok: list
    models: dict
    paths: dict

    def settled(self, cfg, index: int, seed: int = 0) -> dict:
        """Scene `index` of dataset `seed`, sampled and settled."""
        from scenegen import scene

        spec = scene.sample_scene(cfg, self.ok, seed, index)
        return scene.settle_scene(spec, self.models, self.out, cfg)


def demo_parts(cfg=None, out: str | Path | None = None) -> DemoParts:
    """The bundled demo parts ingested into a fresh (or given) folder."""
    from scenegen import catalog
    from scenegen.config import Config

    cfg = cfg or Config()
    out = Path(out or tempfile.mkdtemp(prefix="scenegen-bench-"))
    res = catalog.ingest(catalog.DEMO_DIR, out, cfg.catalog, labels=catalog.DEMO_LABELS,
                         progress=False)
    return DemoParts(out, res.ok, {r.model_id: r for r in res.ok},
                     {r.model_id: out / r.mesh_path for r in res.ok})


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return 0.0


@contextmanager
def timer():
    """with timer() as t: ...; t() -> seconds since the block started (frozen at its end)."""
    t0 = time.perf_counter()
    end = []
    yield lambda: (end[0] if end else time.perf_counter()) - t0
    end.append(time.perf_counter())
