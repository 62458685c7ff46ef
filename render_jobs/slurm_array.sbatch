#!/usr/bin/env bash
# Template (not yet wired to a CLI command): one shard per array task.
#SBATCH --job-name=scenegen
#SBATCH --array=0-99
#SBATCH --cpus-per-task=2
#SBATCH --output=logs/%A_%a.out
set -euo pipefail
OUT=${OUT:?set OUT to the dataset folder prepared by 'scenegen build --dry-run'}
python - <<PY
from pathlib import Path
from scenegen.pipeline import run_shard
from scenegen.store.manifest import read_manifest
from scenegen.config import Config
out = Path("$OUT"); man = read_manifest(out)
i = int("$SLURM_ARRAY_TASK_ID"); e = man["shards"][i]
print(run_shard(out, i, tuple(e["scenes"]), Config.from_dict(man["config"])))
PY
