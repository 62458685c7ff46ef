"""`scenegen status` and `scenegen finalize`: where a planned build stands, and its last step.

Both read only OUT: the plan, the shards' status records and locks, and the shard files, so
they work from any machine that sees OUT, while the shards run elsewhere.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import environment
from ..errors import DamagedFileError
from ..store import paths, schema
from ..store.manifest import file_problem
from . import records
from .plan import manifest_from, read_plan


def status(out: str | Path) -> dict:
    """Counts per state, the failed shards with their reasons and logs, samples and an ETA."""
    out = Path(out)
    plan = read_plan(out)
    by_state: dict[str, list[int]] = {s: [] for s in records.STATES}
    failed, samples, seconds, busy = [], 0, [], []
    other_env: list[int] = []  # complete shards built in another environment than the plan's
    for v in records.judge(out, plan):
        i, rec, state, why = v.index, v.record, v.state, v.why
        by_state[state].append(i)
        if state == "complete":
            if environment.differences(plan.get("environment"), rec.get("environment")):
                other_env.append(i)
            samples += rec.get("rows", 0)
            if rec.get("seconds"):
                seconds.append(rec["seconds"])
        elif state in ("failed", "partial", "corrupt", "stale") and rec is not None:
            failed.append({"index": i, "state": state, "host": rec.get("host"), "error": why,
                           "log": str(paths.log_path(out, i))})
        elif state == "running" and rec is not None:
            busy.append({"index": i, "host": rec.get("host"), "started": rec.get("started")})
    left = len(plan["shards"]) - len(by_state["complete"])
    converting = records.converting_why(out)
    mean = sum(seconds) / len(seconds) if seconds else None
    parallel = max(1, len(by_state["running"]))
    eta = _eta(left, mean, parallel)
    done = by_state["complete"]
    return {
        "out": str(out), "config_hash": plan["config_hash"], "shards": len(plan["shards"]),
        "counts": {k: len(v) for k, v in by_state.items()}, "shards_by_state": by_state,
        "samples": samples,
        "scenes_done": sum(plan["shards"][i]["scenes"][1] - plan["shards"][i]["scenes"][0]
                           for i in done),
        "scenes_planned": plan["scenes_planned"],
        "mean_shard_seconds": round(mean, 1) if mean is not None else None,
        "eta_seconds": eta, "eta_assumes_parallel": parallel,
        "failed": failed, "running": busy,
        "finished": not left and converting is None,
        "converting": converting, "other_environment": other_env,
    }


def _eta(left: int, mean: float | None, parallel: int) -> int | None:
    """Seconds to build `left` shards of `mean` seconds `parallel` at a time (None: nothing
    finished yet to time)."""
    if not left:
        return 0
    return None if mean is None else round(left * mean / parallel)


def format_status(st: dict) -> str:
    c = st["counts"]
    lines = [f"{st['out']}: {c['complete']}/{st['shards']} shards complete, {c['running']} running, "
             f"{c['partial']} partial, {c['missing']} missing, {c['failed']} failed"
             + (f", {c['corrupt']} corrupt" if c["corrupt"] else "")
             + (f", {c['stale']} stale" if c["stale"] else "")
             + f"; {st['samples']} samples, {st['scenes_done']}/{st['scenes_planned']} scenes"]
    if st["eta_seconds"]:
        lines.append(f"ETA {_hms(st['eta_seconds'])} at {st['eta_assumes_parallel']} shard(s) at "
                     f"a time ({st['mean_shard_seconds']} s per shard so far)")
    for f in st["failed"][:30]:
        lines.append(f"  shard {f['index']} {f['state']}: {f['error']}  (log: {f['log']})")
    if len(st["failed"]) > 30:
        lines.append(f"  ... and {len(st['failed']) - 30} more (scenegen status --json)")
    if st.get("other_environment"):
        k = st["other_environment"]
        lines.append(f"  {len(k)} complete shard(s) were built in another environment than the "
                     f"plan's (--accept-environment; their pixels may differ): shards "
                     f"{', '.join(map(str, k[:10]))}{' ...' if len(k) > 10 else ''} (each "
                     f"record's `environment` says which)")
    if st.get("converting"):
        lines.append(f"not servable: {st['converting']}")
    elif st["finished"]:
        lines.append(f"all shards complete: next, scenegen finalize {st['out']}")
    elif c["failed"] or c["partial"] or c["missing"] or c["corrupt"] or c["stale"]:
        lines.append(f"to finish: re-run the same build command, or {retry_advice(st['out'])}")
    return "\n".join(lines)


def _hms(s: float) -> str:
    s = int(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


@dataclass
class FinalizeReport:
    out: Path
    ok: bool
    problems: list[str] = field(default_factory=list)
    shards: int = 0
    samples: int = 0
    seconds: float = 0.0
    qa: dict | None = None
    other_environment: list[int] = field(default_factory=list)  # shards built elsewhere


def verify_shard(out: Path, plan: dict, index: int, rec: dict) -> list[str]:
    """Checksums, schema, row counts, scene range and config hash of one complete shard."""
    from ..store import parquet

    bad = []
    rng = tuple(plan["shards"][index]["scenes"])
    _, coords = schema.layout_of(plan.get("config", {}))
    files = rec.get("files", {})
    for kind in paths.shard_kinds(files):
        f = paths.shard_path(out, kind, index)
        problem, _ = file_problem(f, files.get(kind, {}))  # every byte: no stat cache
        if problem is not None:
            bad.append(f"shard {index}: {problem}")
            continue
        try:
            info = parquet.file_info(f)
        except (DamagedFileError, OSError) as exc:  # truncated or not Parquet
            bad.append(f"shard {index}: {f.relative_to(out)} unreadable ({type(exc).__name__})")
            continue
        if info["columns"] != schema.shard_column_names(kind, coords):
            bad.append(f"shard {index}: {f.relative_to(out)} columns differ from schema "
                       f"{schema.SCHEMA_VERSION}'s (damaged after it was built?): re-running "
                       f"the build command rebuilds it")
        meta = info["metadata"]
        # a migrated record keeps the hash its files carry (file_config_hash)
        written_for = {rec.get("config_hash"), rec.get("file_config_hash", rec.get("config_hash"))}
        if meta.get("config_hash") not in written_for or meta.get("shard_index") != index:
            bad.append(f"shard {index}: {f.relative_to(out)} was written for config "
                       f"{meta.get('config_hash')} shard {meta.get('shard_index')}")
        if kind == paths.CROPS and info["rows"] != rec.get("rows"):
            bad.append(f"shard {index}: {info['rows']} crop rows, its record says {rec.get('rows')}")
        if kind == paths.SCENES and info["rows"] != rng[1] - rng[0]:
            bad.append(f"shard {index}: {info['rows']} scene rows for {rng[1] - rng[0]} planned scenes")
    return bad


def finalize(out: str | Path, run_qa: bool = True, progress: bool = True) -> FinalizeReport:
    """Verify every shard, write the final manifest, run the QA report. Refuses (ok False,
    `problems` listing each shard not complete and how to finish it) on an unfinished build."""
    from ..store.manifest import write_manifest

    t0 = time.perf_counter()
    out = Path(out)
    plan = read_plan(out)
    rep = FinalizeReport(out=out, ok=False, shards=len(plan["shards"]))
    st = status(out)
    rep.other_environment = st["other_environment"]
    if not st["finished"]:
        rep.problems += _unfinished(plan, st)
        rep.seconds = time.perf_counter() - t0
        return rep
    _verify_shards(out, plan, rep, progress)
    from ..store import assets  # every byte of every catalog file, whatever its stat says
    from .plan import recorded_assets

    rep.problems += [f"{p.line()}: {assets.FIX}"
                     for p in assets.problems(out, recorded_assets(out, plan), strict=True)]
    if rep.problems:
        rep.seconds = time.perf_counter() - t0
        return rep
    man = manifest_from(out, plan, extra={"finalized": records.now(), "verified": True,
                                          "samples": rep.samples,
                                          "built_elsewhere": rep.other_environment})
    write_manifest(out, man)
    rep.ok = True
    if run_qa:
        from ..qa.report import run_qa as qa

        path, doc, ok = qa(out)
        rep.qa = {"report": str(path), "ok": ok,
                  "failed_checks": [c["name"] for c in doc["checks"] if not c["passed"]]}
        rep.ok = ok
    rep.seconds = time.perf_counter() - t0
    return rep


def _unfinished(plan: dict, st: dict) -> list[str]:
    """One line for each shard of an unfinished build that is not complete: its scenes,
    its state and, for a failed one, its error."""
    lines = []
    for state in ("missing", "partial", "failed", "corrupt", "stale", "running"):
        for i in st["shards_by_state"][state]:
            why = next((f["error"] for f in st["failed"] if f["index"] == i), "")
            lines.append(f"shard {i} (scenes {plan['shards'][i]['scenes'][0]}.."
                         f"{plan['shards'][i]['scenes'][1] - 1}): {state}"
                         + (f": {why}" if why else ""))
    return lines


def _verify_shards(out: Path, plan: dict, rep: FinalizeReport, progress: bool) -> None:
    """Every shard verified (verify_shard) into `rep`: its problems, its samples, and the
    sample_ids that two shards share."""
    from tqdm import tqdm

    from ..store import parquet

    seen: set[str] = set()
    for s in tqdm(plan["shards"], desc="verify", unit="shard", disable=not progress):
        i = s["index"]
        problems = verify_shard(out, plan, i, records.read_record(out, i))
        rep.problems += problems
        if problems:
            continue
        ids = parquet.read_table(paths.shard_path(out, paths.CROPS, i),
                                 columns=["sample_id"]).column(0).to_pylist()
        seen.update(ids)
        rep.samples += len(ids)
    if len(seen) != rep.samples:
        rep.problems.append(f"{rep.samples - len(seen)} duplicate sample_id values across shards")


def retry_advice(out: str | Path) -> str:
    """How to build what is not complete: the submit of the backend OUT was last submitted
    to (OUT/jobs/submissions.json), any backend where there was none, or one shard."""
    from .backends import BACKENDS
    from .backends.common import last_backend

    last = last_backend(Path(out))
    backend = last if last in BACKENDS else "|".join(BACKENDS)
    return (f"scenegen submit {out} --backend {backend} --retry-failed (or scenegen run-shard "
            f"{out} --index I)")
