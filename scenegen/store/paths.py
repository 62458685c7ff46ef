"""Where every file of a dataset (or catalog) folder lives: the one definition of the layout.

    OUT/manifest.json                  the build record (config, hash, shards and their status)
    OUT/models.parquet                 catalog records; OUT/models/<id>.ply, collision/<id>.obj
    OUT/views.parquet                  the 80- and 168-view spheres
    OUT/depth_views/<model_id>.parquet depth views of each model
    OUT/crops/shard-NNNNN.parquet      training samples
    OUT/scenes/shard-NNNNN.parquet     one row per scene
    OUT/frames/shard-NNNNN.parquet     one row per camera: the whole frame (output.frames)
    OUT/logs/                          per-shard logs (shard-NNNNN.log), scheduler output
    OUT/plan.json                      the plan: config, hash, seed, shard -> scene range
    OUT/status/shard-NNNNN.json|.lock  per-shard status record and lock (pipeline.records)
    OUT/status/shard-NNNNN.hashed      when the shard's files were last hashed (manifest.py)
    OUT/status/convert.json            while `scenegen convert` rewrites the images (convert.py)
    OUT/ingest/plan.json               a cluster ingest's chunks (pipeline/jobs/chunks.py), and each
    OUT/ingest/chunk-NNNNN.json|.lock  chunk task's record and lock
    OUT/jobs/                          scheduler scripts and manifests written by `submit`
    OUT/retired/<kind>/                shard files, records and logs a re-plan with fewer
                                       scenes no longer has (out of the way of plain tools)
    OUT/.scenegen-*.lock               who writes the folder (store/locks.py)
"""

from __future__ import annotations

from pathlib import Path

MANIFEST = "manifest.json"
MODELS = "models.parquet"
VIEWS = "views.parquet"
DEPTH_VIEWS = "depth_views"
CROPS = "crops"
SCENES = "scenes"
LOGS = "logs"
FRAMES = "frames"  # whole frames of every camera (output.frames = true)
PASSES = "passes"  # the pass EXRs `--keep-frames` keeps (debugging)
PLAN = "plan.json"
STATUS = "status"
JOBS = "jobs"
RETIRED = "retired"
CONVERT_JOURNAL = "convert.json"  # in STATUS: a conversion under way (pipeline/convert.py)
INGEST = "ingest"  # a cluster ingest's plan and chunk records (pipeline/jobs/chunks.py)
SHARD_KINDS = (CROPS, SCENES)  # every shard writes these
OPTIONAL_KINDS = (FRAMES,)  # and these when the config asks; its record lists what it wrote


def shard_kinds(files: dict) -> tuple[str, ...]:
    """The kinds of file a shard has: SHARD_KINDS, and the optional ones its record lists."""
    return (*SHARD_KINDS, *(k for k in OPTIONAL_KINDS if k in files))


def shard_name(index: int) -> str:
    return f"shard-{index:05d}.parquet"


def shard_path(out: str | Path, kind: str, index: int) -> Path:
    """OUT/<kind>/shard-NNNNN.parquet, kind one of SHARD_KINDS or OPTIONAL_KINDS."""
    return Path(out) / kind / shard_name(index)


def depth_view_path(out: str | Path, model_id: str) -> Path:
    return Path(out) / DEPTH_VIEWS / f"{model_id}.parquet"


def temp_beside(path: Path, pid: int) -> Path:
    """The temporary name a file is written under before it is renamed into place."""
    return path.with_name(f".{path.name}.tmp{pid}")


def _status_file(out: str | Path, folder: str, suffix: str, index: int) -> Path:
    return Path(out) / folder / shard_name(index).replace(".parquet", suffix)


def record_path(out: str | Path, index: int) -> Path:
    """OUT/status/shard-NNNNN.json: the shard's status record."""
    return _status_file(out, STATUS, ".json", index)


def lock_path(out: str | Path, index: int) -> Path:
    """OUT/status/shard-NNNNN.lock: held (flock) while a process builds the shard."""
    return _status_file(out, STATUS, ".lock", index)


def hashed_path(out: str | Path, index: int) -> Path:
    """OUT/status/shard-NNNNN.hashed: the stat of each shard file when its bytes last hashed
    to the recorded sha256 (so that `status` need not hash unchanged files again)."""
    return _status_file(out, STATUS, ".hashed", index)


def log_path(out: str | Path, index: int) -> Path:
    """OUT/logs/shard-NNNNN.log: every attempt's log."""
    return _status_file(out, LOGS, ".log", index)


def ingest_plan_path(out: str | Path) -> Path:
    """OUT/ingest/plan.json: the files a cluster ingest's chunk tasks read."""
    return Path(out) / INGEST / "plan.json"


def chunk_path(out: str | Path, index: int, suffix: str) -> Path:
    """OUT/ingest/chunk-NNNNN.json (its record) or .lock (held while a task runs it)."""
    return Path(out) / INGEST / f"chunk-{index:05d}{suffix}"
