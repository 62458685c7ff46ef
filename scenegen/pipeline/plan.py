"""Planning a build: versions, shard ranges, and the assets every shard shares.

`prepare` ingests the catalog into OUT and writes views.parquet and the depth views; after it,
each shard is a pure function of (config, OUT's catalog, shard index).
"""

from __future__ import annotations

import logging
import math
import sys
from importlib import metadata
from pathlib import Path

from .. import __version__, catalog
from ..config import Config
from ..errors import BuildError

log = logging.getLogger(__name__)


def versions() -> dict[str, str]:
    out = {"scenegen": __version__, "python": sys.version.split()[0]}
    for pkg in ("bpy", "pybullet", "trimesh", "numpy", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "missing"
    return out


def plan_shards(n_scenes: int, shard_size: int) -> list[tuple[int, int]]:
    """Scene ranges [start, stop) of each shard."""
    n = math.ceil(n_scenes / shard_size) if n_scenes > 0 else 0
    return [(i * shard_size, min((i + 1) * shard_size, n_scenes)) for i in range(n)]


def prepare(cfg: Config, out: Path, models_dir: Path | None, labels_path: Path | None,
            progress: bool = True, workers: int | None = None) -> catalog.IngestResult:
    """Catalog, views.parquet and depth views: everything shards share."""
    from ..crops.depth_views import write_depth_views
    from ..posemath import views
    from ..store import parquet, paths

    if models_dir is None:
        models_dir, labels_path = catalog.DEMO_DIR, labels_path or catalog.DEMO_LABELS
    result = catalog.ingest(models_dir, out, cfg.catalog, labels=labels_path,
                            progress=progress, workers=workers)
    if not result.ok:
        raise BuildError(f"{models_dir}: no usable model among {len(result.records)} files\n"
                         f"{result.summary()}")
    cols = views.views_table()
    rows = [dict(zip(cols, vals)) for vals in zip(*cols.values())]
    parquet.write(out / paths.VIEWS, rows)
    write_depth_views(out, result.ok, cfg.labels.depth_view_size, progress=progress)
    return result
