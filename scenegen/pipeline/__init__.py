"""Running a build: planning, one shard, and the local process pool. No scheduler knowledge.

    plan.py   versions, shard ranges, the shared assets (catalog, views, depth views)
    shard.py  one shard, a pure function of (config, catalog, index), written atomically
    local.py  `scenegen build`: every shard in a local process pool, resumable
"""

from .local import BuildReport, build
from .plan import plan_shards, prepare
from .shard import run_shard

__all__ = ["BuildReport", "build", "plan_shards", "prepare", "run_shard"]
