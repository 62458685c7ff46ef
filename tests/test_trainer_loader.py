"""The trainer's side (issue 62) on a real build: a reader killed mid-epoch and resumed from
its last state, in the same world and in another, reads the rest of the epoch exactly once;
the torch DataLoader of batches (dataset/loader.py) hands out what the reader does with 0
and 2 workers and resumes the same way; and a real torch.distributed (gloo) loop of 2 and 3
ranks with a collective every step finishes on shards that do not split evenly."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from scenegen import dataset

CHILD = r"""
import json, sys, time
from scenegen import dataset
from scenegen.dataset.epochs import merged
out, log, world, stop = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
ds = dataset.open(out)
ranks = [ds.batches(2, seed=3, rank=r, world=world, balance="drop") for r in range(world)]
its = [iter(b) for b in ranks]
with open(log, "w") as f:
    for step in range(10 ** 6):
        got = [next(it, None) for it in its]
        if any(g is None for g in got):
            break
        ids = [list(map(str, g["sample_id"])) for g in got]
        f.write(json.dumps({"ids": ids, "state": merged([b.state_dict() for b in ranks])}) + "\n")
        f.flush()
        if step + 1 == stop:
            time.sleep(600)  # killed here
"""


def _ids(ds, order):
    return [str(x) for x in ds.batch(order)["sample_id"]] if len(order) else []


@pytest.mark.parametrize("world_then, world_now", [(1, 1), (2, 3)])
def test_a_reader_killed_mid_epoch_resumes_to_read_the_rest_exactly_once(
        tiny_build, tmp_path, world_then, world_now):
    _, out, *_ = tiny_build
    ds = dataset.open(out)
    log = tmp_path / "read.jsonl"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(out), str(log), str(world_then),
                             "2"])
    t0 = time.time()
    while time.time() - t0 < 120:
        if log.exists() and len(log.read_text().splitlines()) >= 2:
            break
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)  # no chance to save anything more
    proc.wait()
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert len(lines) == 2
    read = [i for ln in lines for ids in ln["ids"] for i in ids]
    state = lines[-1]["state"]
    resumed = [ds.batches(2, seed=3, rank=r, world=world_now, balance="drop")
               for r in range(world_now)]
    rest = []
    for b in resumed:
        b.load_state_dict(state)
        rest += [str(i) for batch in b for i in batch["sample_id"]]
        assert b.epoch == 1  # the epoch ended, the next begins
    whole = [i for r in range(world_then) for i in
             _ids(ds, ds.epoch(seed=3, rank=r, world=world_then, balance="drop"))]
    assert len(read) + len(rest) == len(set(read) | set(rest))  # nothing read twice
    missing = set(map(str, ds.batch(np.arange(len(ds)))["sample_id"])) - set(read) - set(rest)
    assert len(missing) < world_then + world_now  # only the drops of the two runs
    if world_then == world_now == 1:
        assert read + rest == whole  # the same order as one uninterrupted epoch


@pytest.mark.parametrize("workers", [0, 2])
def test_the_dataloader_of_batches_hands_out_the_readers_order_and_resumes(tiny_build,
                                                                          workers):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import torch

    from scenegen.dataset.loader import loader

    _, out, *_ = tiny_build
    ds = dataset.open(out)
    want = [str(x) for b in ds.batches(3, seed=1) for x in b["sample_id"]]
    kw = {"multiprocessing_context": "fork"} if workers else {}
    dl = loader(ds, 3, seed=1, num_workers=workers, **kw)
    got, state = [], None
    for k, b in enumerate(dl):
        assert isinstance(b["rgb"], torch.Tensor) and b["rgb"].dtype == torch.uint8
        got += [str(x) for x in b["sample_id"]]
        if k == 1:
            state = dl.state_dict()
        # the pixels the reader decodes (a worker decodes them into shared memory)
        ref = ds.batch(ds.batches(3, seed=1).order()[3 * k:3 * k + 3])
        for key in ("rgb", "mask", "depth"):
            assert np.array_equal(b[key].numpy(), ref[key]), (key, k)
    assert got == want and len(got) == len(ds)
    again = loader(ds, 3, seed=1, num_workers=workers, **kw)
    again.load_state_dict(state)
    assert [str(x) for b in again for x in b["sample_id"]] == want[6:]


def test_a_second_open_in_one_process_reads_no_footer(tiny_build, monkeypatch):
    """Footers are read once per process (opening._FOOTERS, under the manifest's digest): a
    second open of the same dataset reads none, and with the cache emptied every shard's
    footer is read again, to the same dataset."""
    from scenegen.dataset import opening, sources

    _, out, *_ = tiny_build
    first = dataset.open(out)
    reads = []
    footer = sources.Folder.footer
    monkeypatch.setattr(sources.Folder, "footer",
                        lambda self, rel: reads.append(rel) or footer(self, rel))
    again = dataset.open(out)
    assert reads == [] and again.model_ids() == first.model_ids()
    monkeypatch.setattr(opening, "_FOOTERS", {})
    fresh = dataset.open(out)
    assert len(reads) == len(fresh.shard_paths) > 1 and fresh.model_ids() == first.model_ids()


DDP = r"""
import os, sys
import torch, torch.distributed as dist
from scenegen import dataset
from scenegen.dataset.loader import loader
rank, world, port, out, split = (int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4],
                                 sys.argv[5])
dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank,
                        world_size=world)
dl = loader(dataset.open(out, split="train", split_file=split), 2, seed=0, rank=rank,
            world=world)
seen, steps = [], 0
for b in dl:
    t = torch.tensor([float(len(b["sample_id"]))])
    dist.all_reduce(t)  # a collective every step: a short rank would leave its peers waiting
    seen += [str(x) for x in b["sample_id"]]
    steps += 1
dist.barrier()
print("RESULT", rank, steps, ",".join(seen), flush=True)
dist.destroy_process_group()
"""


@pytest.mark.parametrize("world", [2, 3])
def test_a_gloo_loop_with_a_collective_every_step_finishes_on_uneven_shards(tiny_build, world,
                                                                          tmp_path):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import socket

    _, out, *_ = tiny_build
    split = tmp_path / "split.json"  # two of the three parts: shards of unequal counts
    mids = sorted(dataset.open(out).models)
    split.write_text(json.dumps({"train": mids[:2], "test": mids[2:]}))
    ds = dataset.open(out, split="train", split_file=split)
    rows = [len(np.nonzero(ds._index[:, 0] == k)[0]) for k in range(len(ds._shards))]
    assert len(set(rows)) > 1, rows  # whole shards would give the ranks 9 and 3 (2 ranks)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    procs = [subprocess.Popen([sys.executable, "-c", DDP, str(r), str(world), str(port),
                               str(out), str(split)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for r in range(world)]
    results = []
    for p in procs:
        so, se = p.communicate(timeout=300)
        assert p.returncode == 0, se[-2000:]
        line = next(x for x in so.splitlines() if x.startswith("RESULT"))
        _, r, steps, ids = line.split(" ", 3)
        results.append((int(steps), ids.split(",")))
    assert len({s for s, _ in results}) == 1  # every rank the same number of steps
    seen = [i for _, ids in results for i in ids]
    every = {str(x) for x in ds.batch(np.arange(len(ds)))["sample_id"]}
    assert set(seen) == every and len(seen) - len(every) < world  # padded, as chosen
