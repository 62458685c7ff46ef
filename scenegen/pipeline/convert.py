"""`scenegen convert OUT --images png|sga1`: a built dataset rewritten in the other image
layout (output.images) without rendering: crops, whole frames and depth views.

What it writes is what a build with the other `output.images` writes, byte for byte (the
same writers, `shard.write_table` and `depth_views.write_views_file`, and the same
encoders, `images.encode_cell`): plan.json and every footer take the other config and its
hash, each shard's status record its new files' checksums, and the manifest is written
again. Converting back gives the original files.

- **Verified.** Each new file is read back before it replaces the old one: every image cell
  decodes to the array the old cell holds, and every other cell is equal.
- **Atomic.** A new file is written beside the old one (`.shard-NNNNN.parquet.convert`),
  then the shard's record, then the files are renamed into place; a reader never sees half
  a file, and the old bytes stay until the new ones are verified.
- **Resumable.** OUT/status/convert.json says a conversion is under way from its first
  write to its last. A stopped one (a signal, a crash, a full disk) is finished by the same
  command (or undone by the reverse one); until then the reader, `plan`, `build` and
  `export bop` refuse the folder, naming that command.

It holds OUT's writer lock and its shards lock (no shard task may run), and converts only a
dataset whose every planned shard is complete.
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import BuildError, UsageError
from ..store.complete import LAYOUTS, converting, journal_path
from ..store.complete import other_layout as _other

log = logging.getLogger(__name__)

PENDING = ".convert"  # a verified new file, beside the one it replaces


@dataclass
class ConvertReport:
    images: str
    shards: int = 0  # shards converted by this run
    shards_before: int = 0  # already in the layout (an earlier, stopped run)
    views: int = 0  # depth views files converted
    views_before: int = 0
    bytes_before: int = 0  # of the files converted, before and after
    bytes_after: int = 0
    seconds: float = 0.0


def convert(out: str | Path, images: str, progress: bool = True, wait: bool = False,
            command: str = "scenegen convert") -> ConvertReport:
    """Rewrite OUT in the `images` layout ("sga1" or "png"); see the module's docstring."""
    from ..store import locks
    from .plan import _held_shards

    out = Path(out)
    if images not in LAYOUTS:
        raise UsageError(f"--images {images!r}: one of {', '.join(LAYOUTS)}")
    with locks.hold(out, command, wait=wait), \
            locks.hold(out, command, name=locks.SHARDS,
                       busy=lambda _: _held_shards(out, "convert")):
        return _convert(out, images, progress)


def _convert(out: Path, images: str, progress: bool) -> ConvertReport:
    from tqdm import tqdm

    from ..store import paths
    from ..store.manifest import atomic_write_text, write_manifest
    from .plan import manifest_from, plan_config, read_plan, recorded_assets

    t0 = time.perf_counter()
    journal = converting(out)
    before = journal["plan"] if journal is not None else read_plan(out)
    source = plan_config(before)
    if journal is None and source.output.images == images:
        return ConvertReport(images, shards_before=len(before["shards"]))
    layouts = _layouts(out, before, source)
    cfg = layouts[images]
    _sweep(out)
    todo = _shards_to_convert(out, before, layouts, images)
    recorded = recorded_assets(out, before)
    _check_catalog(out, recorded)  # before the journal: a refusal leaves the folder as it was
    _check_views(out, images, source.output.images, recorded)
    _journal(out, journal, images, before)
    rep = ConvertReport(images, shards_before=len(before["shards"]) - len(todo))
    bar = tqdm(total=len(todo), desc=f"convert to {images}", unit="shard",
               disable=not progress, leave=False)
    try:
        _convert_views(out, images, rep)
        for index, rec in todo:
            _convert_shard(out, index, rec, cfg, rep)
            bar.update(1)
    finally:
        bar.close()
    plan = {**before, "config": cfg.to_dict(), "config_hash": cfg.hash(),
            "converted": [*before.get("converted", []),
                          {"images": images, "at": _now()}],
            "assets": _views_recorded(out, recorded)}
    atomic_write_text(out / paths.PLAN, json.dumps(plan, indent=1, sort_keys=True))
    write_manifest(out, manifest_from(out, plan))
    journal_path(out).unlink()
    rep.seconds = round(time.perf_counter() - t0, 2)
    return rep


def _journal(out: Path, journal: dict | None, images: str, before: dict) -> None:
    """The conversion's journal written where there is none, or one of the other way (a
    stopped one's reverse: this way now, since its start)."""
    from ..store.manifest import atomic_write_text

    if journal is not None and journal["images"] == images:
        return
    since = journal.get("since", _now()) if journal is not None else _now()
    atomic_write_text(journal_path(out), json.dumps(
        {"images": images, "since": since, "plan": before}, indent=1, sort_keys=True))


def _layouts(out: Path, before: dict, source) -> dict:
    """{layout: its config} for the plan's layout (`source`) and the other one (a stopped
    run's reverse: back to source); BuildError for a plan an earlier scenegen hashed."""
    from .plan import plan_config

    if source.hash() != before["config_hash"]:
        raise BuildError(f"{out}: its plan was written by an earlier scenegen (config hash "
                         f"{before['config_hash']}, this version hashes its config "
                         f"{source.hash()}); re-run `scenegen plan` with the same options "
                         f"first, which migrates it, then convert")
    target = plan_config(before)
    target.output.images = _other(source.output.images)
    return {source.output.images: source, _other(source.output.images): target}


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _shards_to_convert(out: Path, before: dict, layouts: dict, images: str) -> list:
    """[(index, status record)] of the shards still in the other layout, once the renames a
    stopped run left are finished; BuildError naming the shards that are complete in
    neither layout (finish the build first)."""
    from ..store import complete, paths
    from .plan import recorded_assets

    # the depth views are judged by _check_views: some may be converted already
    catalog = {k: v for k, v in recorded_assets(out, before).items()
               if not k.startswith(f"{paths.DEPTH_VIEWS}/")}
    plans = {k: {**before, "config_hash": c.hash(), "assets": catalog}
             for k, c in layouts.items()}
    for s in before["shards"]:
        _finish_renames(out, s["index"])
    verdicts = {k: complete.judge(out, p) for k, p in plans.items()}
    todo, bad = [], []
    for i, s in enumerate(before["shards"]):
        if verdicts[images][i].state == "complete":
            continue
        v = verdicts[_other(images)][i]
        if v.state == "complete":
            todo.append((s["index"], v.record))
        else:
            bad.append(v)
    if bad:
        lines = "; ".join(v.line() for v in bad[:3]) + (" ..." if len(bad) > 3 else "")
        raise BuildError(f"{out}: {len(bad)} of {len(before['shards'])} shards are not complete "
                         f"({lines}); finish the build first (re-run the build command), then "
                         f"convert")
    return todo


def _sweep(out: Path) -> None:
    """What a stopped run left half-written (a verified pending shard file stays: its record
    may name it)."""
    from ..store import paths

    for folder in (*paths.SHARD_KINDS, *paths.OPTIONAL_KINDS, paths.DEPTH_VIEWS):
        for p in (out / folder).glob(f".*{PENDING}.tmp*"):
            p.unlink(missing_ok=True)
    for p in (out / paths.DEPTH_VIEWS).glob(f".*{PENDING}"):
        p.unlink(missing_ok=True)


def _pending(path: Path) -> Path:
    return path.with_name(f".{path.name}{PENDING}")


def _finish_renames(out: Path, index: int) -> None:
    """A shard whose record already names its new files (a run stopped between the record
    and the renames): each verified new file that its record names is renamed into place,
    whichever way this run converts (the shard is then whole in the layout its record
    names, and converted from there)."""
    from ..store import paths
    from ..store.complete import read_record
    from ..store.hashing import sha256_file
    from ..store.manifest import remember_hashes

    waiting = [k for k in (*paths.SHARD_KINDS, *paths.OPTIONAL_KINDS)
               if _pending(paths.shard_path(out, k, index)).exists()]
    if not waiting:
        return
    rec = read_record(out, index) or {}
    for kind in waiting:
        new = _pending(paths.shard_path(out, kind, index))
        want = rec.get("files", {}).get(kind, {})
        if sha256_file(new) == want.get("sha256"):
            os.replace(new, paths.shard_path(out, kind, index))
        else:  # written before the run stopped short of the record: converted again
            new.unlink()
    remember_hashes(out, index, rec.get("files", {}))


def _convert_shard(out: Path, index: int, rec: dict, cfg, rep: ConvertReport) -> None:
    """One shard's files in cfg's layout: each new file written and verified beside the old,
    then the record naming the new files, then the renames."""
    from .. import stopping
    from ..store import paths
    from ..store.manifest import remember_hashes
    from . import records

    stopping.check()
    files = {}
    for kind in paths.shard_kinds(rec["files"]):
        path = paths.shard_path(out, kind, index)
        files[kind] = _convert_file(path, kind, cfg)
        rep.bytes_before += rec["files"][kind]["bytes"]
        rep.bytes_after += files[kind]["bytes"]
    new = {**rec, "config_hash": cfg.hash(), "files": files}
    new.pop("file_config_hash", None)  # the new footers carry the new hash
    with stopping.deferred():  # the record and its renames, not one without the other
        records.write_record(out, index, new)
        stopping.pause_point("convert-renames")
        for kind in files:
            path = paths.shard_path(out, kind, index)
            os.replace(_pending(path), path)
    remember_hashes(out, index, files)
    rep.shards += 1
    stopping.pause_point("convert-shard")


def _convert_file(path: Path, kind: str, cfg) -> dict:
    """PATH's rows and footer in cfg's layout, written to its pending name and verified
    against PATH; returns the new file's {"bytes", "sha256"}."""
    from ..store import images as codec
    from ..store import parquet, paths
    from .shard import write_table

    rows = parquet.read(path)
    meta = {k: v for k, v in parquet.file_info(path)["metadata"].items()
            if k != "schema_version"}  # (parquet.write writes it)
    meta.update(config_hash=cfg.hash(), config=cfg.to_dict())
    images = cfg.output.images
    new_rows = [codec.recode_row(r, images) for r in rows]
    if kind == paths.SCENES:  # each scene's spec names the config it was made with
        for r in new_rows:
            r["spec"] = json.dumps({**json.loads(r["spec"]), "config_hash": cfg.hash()},
                                   sort_keys=True)
    pending = _pending(path)
    digest = write_table(pending, kind, new_rows, meta, images, cfg.output.object_coords)
    _verify(pending, new_rows if kind == paths.SCENES else rows)
    return digest


def _verify(path: Path, rows: list[dict]) -> None:
    """BuildError (the pending file removed) unless every cell of PATH equals `rows`' (image
    cells: the arrays they decode to, dtype and shape too)."""
    import numpy as np

    from ..store import images as codec
    from ..store import parquet

    got = parquet.read(path)
    if len(got) != len(rows):
        path.unlink(missing_ok=True)
        raise BuildError(f"{path}: {len(got)} rows read back, {len(rows)} written")
    for i, (a, b) in enumerate(zip(rows, got)):
        for k, v in a.items():
            if k in codec.IMAGE_CELLS:
                x, y = codec.stored_array(k, v), codec.stored_array(k, b[k])
                same = x.dtype == y.dtype and np.array_equal(x, y)
            else:
                same = v == b[k]
            if not same:
                path.unlink(missing_ok=True)
                raise BuildError(f"{path.with_name(path.name.removeprefix('.').removesuffix(PENDING))}:"
                                 f" row {i}'s {k} does not read back equal after conversion "
                                 f"(left unchanged); please report this")


def _check_catalog(out: Path, recorded: dict) -> None:
    """DamagedFileError naming the first catalog file (but the depth views, which
    `_check_views` judges) that is not what its writer recorded."""
    from ..store import assets, paths

    views = f"{paths.DEPTH_VIEWS}/"
    assets.check(out, {k: v for k, v in recorded.items() if not k.startswith(views)},
                 "nothing converted")


def _views_recorded(out: Path, recorded: dict) -> dict:
    """The plan's record of the shared files once the depth views are converted: theirs
    hashed now (this command wrote them), every other file's as it was recorded."""
    from ..store import assets, paths

    views = f"{paths.DEPTH_VIEWS}/"
    now = assets.record(out)
    return {**{k: v for k, v in recorded.items() if not k.startswith(views)},
            **{k: v for k, v in now.items() if k.startswith(views)}}


def _check_views(out: Path, images: str, layout: str, recorded: dict) -> None:
    """Every depth views file still to convert has its key and, where it is still in the
    recorded `layout`, the bytes `recorded` (the plan's record) holds: DamagedFileError or
    BuildError naming it and the fix otherwise, before anything is written. A file a
    stopped conversion wrote was verified when it was written."""
    from ..crops.depth_views import rekeyed
    from ..store import assets, parquet, paths

    for path in sorted((out / paths.DEPTH_VIEWS).glob("*.parquet")):
        key = parquet.file_info(path)["metadata"].get("views_key")
        if key is None:
            raise BuildError(f"{path}: depth views written before their key was recorded; "
                             f"re-run `scenegen plan` (same options) first, which writes them "
                             f"again, then convert")
        if rekeyed(key, images) != key and rekeyed(key, layout) == key:
            assets.verify(out, f"{paths.DEPTH_VIEWS}/{path.name}", recorded)


def _convert_views(out: Path, images: str, rep: ConvertReport) -> None:
    """Every model's depth views file in the `images` layout (each replaced atomically once
    verified; a file already in it, by its footer's views_key, is left)."""
    from ..crops.depth_views import rekeyed, write_views_file
    from ..store import images as codec
    from ..store import parquet, paths

    for path in sorted((out / paths.DEPTH_VIEWS).glob("*.parquet")):
        key = parquet.file_info(path)["metadata"]["views_key"]  # (_check_views: there)
        if rekeyed(key, images) == key:
            rep.views_before += 1
            continue
        rows = parquet.read(path)
        pending = _pending(path)
        write_views_file(pending, [codec.recode_row(r, images, depth_view=True) for r in rows],
                         rekeyed(key, images),
                         images)
        _verify(pending, rows)
        rep.bytes_before += path.stat().st_size
        rep.bytes_after += pending.stat().st_size
        os.replace(pending, path)
        rep.views += 1
