"""The one skeleton every export is written through (BOP, Hugging Face, and any later one):

    publish(dataset, dest, Exporter(...), force=, wait=, complete_only=)

1. **Where.** DEST is not the dataset, does not lie inside it and does not hold it; a DEST
   that holds files but no scenegen export is refused (never replaced, not even with
   --force: it may be a user's folder or another dataset).
2. **What is complete.** The dataset is not mid-conversion, and every planned shard is
   judged by the one completeness rule (store/complete.py `judge`: config, catalog, and the
   sha256 of every file now): a stale, corrupt or unfinished shard refuses the export in
   one line naming it, or is left out and listed (`complete_only`).
3. **Who writes DEST.** DEST's writer lock, held in a file beside DEST
   (PARENT/.NAME.scenegen-writer.lock, so that it outlives the final rename) from before
   the first write to the last: a second export into DEST is refused naming the first, or
   waits (`wait`).
4. **A temporary folder per process**, PARENT/.NAME.partial-PID. A resumable exporter
   starts from what a stopped export of this dataset into DEST left there, or from DEST's
   own files (hard links: every export file is written under a temporary name and renamed,
   so DEST's copies are never changed); the others start empty.
5. **Bytes as recorded.** The exporter reads every shard and catalog file through
   `Source` (the shards, models.parquet, models_info.json, views.parquet, the depth views
   and each model's mesh), which reads the bytes once, checks them against their recorded
   sha256 (store/assets.py) and parses what it checked (a file changed after the judgement
   is DamagedFileError).
6. **The final rename.** DEST is then replaced whole (the old one renamed aside and
   removed), so DEST is always the last complete export or absent; a stopped export
   leaves its partial folder, which the next export resumes (or removes).

A new export format gets all of this by being an `Exporter`: its name, whether it resumes,
and `write(source, folder)`.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import DamagedFileError, UsageError
from ..stopping import pause_point
from ..store import paths

RECORD = "scenegen_export.json"  # in every export: which dataset and format it holds


@dataclass
class Exporter:
    """One export format: `name` ("bop", "hf"), whether a stopped or earlier export of the
    same dataset is a start (`resumable`), `write(source, folder) -> result`, which writes
    the export into `folder` (its record RECORD too, with "format" and "identity"), and
    `check(source)`, which refuses a dataset the format cannot take before anything is
    written (UsageError)."""

    name: str
    write: Callable[[Source, Path], Any]
    resumable: bool = False
    check: Callable[[Source], Any] | None = None


@dataclass
class Source:
    """The dataset as the export may read it: its manifest, the status records of the
    complete shards (index order), the shards left out (lines), and its identity."""

    root: Path
    manifest: dict
    shards: list[dict]
    left_out: list[str]
    identity: str

    def path(self, kind: str, record: dict) -> Path:
        return paths.shard_path(self.root, kind, record["index"])

    def table(self, kind: str, record: dict, columns: list[str] | None = None):
        """A shard file (`kind` of paths.SHARD_KINDS / OPTIONAL_KINDS) as an Arrow table,
        parsed from bytes that hash to its record's sha256 (DamagedFileError otherwise)."""
        from ..store import parquet

        path = self.path(kind, record)
        want = record.get("files", {}).get(kind)
        if want is None:
            raise DamagedFileError(f"{path}: its shard's record lists no such file; re-run "
                                   f"the build command, which rebuilds it")
        return parquet.table_from_bytes(path, self._checked(path, want), columns)

    def rows(self, kind: str, record: dict, columns: list[str] | None = None) -> list[dict]:
        return self.table(kind, record, columns).to_pylist()

    def asset_names(self) -> list[str]:
        """The shared files the manifest records (relative paths), or for a manifest of an
        older scenegen, those the folder holds."""
        from ..store import assets

        recorded = self.manifest.get("assets")
        return sorted(recorded) if recorded else assets.shared_files(self.root)

    def asset(self, rel: str) -> bytes:
        """A file every shard shares (models.parquet, models_info.json, views.parquet,
        depth_views/X.parquet), its bytes checked against the manifest's record of them (a
        manifest of an older scenegen records none: as they are)."""
        from ..store import assets

        want = (self.manifest.get("assets") or {}).get(rel)
        return assets.read(self.root, rel, want.get("sha256") if want else None)

    def asset_rows(self, rel: str) -> list[dict]:
        from ..store import parquet

        return parquet.table_from_bytes(self.root / rel, self.asset(rel)).to_pylist()

    def catalog(self) -> dict:
        """model_id -> ModelRecord of every usable model, from models.parquet's checked bytes."""
        from ..catalog.records import records_from_rows

        return {r.model_id: r for r in records_from_rows(self.asset_rows(paths.MODELS))
                if r.status == "ok"}

    def models_info(self) -> dict:
        """models_info.json, from its checked bytes."""
        from ..store import assets

        return json.loads(self.asset(assets.MODELS_INFO))

    def environments(self) -> dict:
        """What every export record says of where its shards were built: the plan's
        environment, whether it accepted others (--accept-environment), and each exported
        shard built in another: what differs, and whether its task accepted it."""
        from .. import environment

        plan_env = self.manifest.get("environment")
        accepted = bool(self.manifest.get("accept_other_environments"))
        elsewhere = {str(r["index"]): {"differs": "; ".join(d[:4]),
                                       "accepted": accepted or bool(r.get("accepted_environment"))}
                     for r in self.shards
                     if (d := environment.differences(plan_env, r.get("environment")))}
        return {"plan": environment.short(plan_env),
                "accept_other_environments": bool(self.manifest.get("accept_other_environments")),
                "built_elsewhere": elsewhere}

    def mesh(self, rec):
        """A usable model's mesh (trimesh, unprocessed) from the bytes of its mesh_path,
        checked against the sha256 its models.parquet row records."""
        import io

        import trimesh

        from ..store import assets

        data = assets.read(self.root, rec.mesh_path, rec.mesh_sha256 or None)
        return trimesh.load(io.BytesIO(data), file_type="ply", process=False)

    @staticmethod
    def _checked(path: Path, want: dict) -> bytes:
        data = _read(path)
        if hashlib.sha256(data).hexdigest() != want.get("sha256"):
            raise DamagedFileError(
                f"{path}: its bytes are not those recorded when it was built (changed during "
                f"the export?); `scenegen status` lists it, re-running the build rebuilds it; "
                f"then export again")
        return data


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DamagedFileError(f"{path}: missing (deleted during the export?); re-running the "
                               f"build rebuilds it; then export again") from None


def check_dest(dataset: Path, dest: Path) -> None:
    """UsageError when DEST is the dataset, lies inside it, holds it, or is a file."""
    src, d = dataset.resolve(), dest.resolve()
    if d == src:
        raise UsageError(f"{dest}: is the dataset itself; give another DEST (an export never "
                         f"writes into its source)")
    if src in d.parents:
        raise UsageError(f"{dest}: lies inside the dataset {dataset}; give a DEST outside it")
    if d in src.parents:
        raise UsageError(f"{dest}: holds the dataset {dataset} (replacing DEST would delete "
                         f"it); give a DEST beside it")
    if dest.exists() and not dest.is_dir():
        raise UsageError(f"{dest}: is a file; give a folder")


def complete_shards(dataset: Path, complete_only: bool = False) -> tuple[dict, list[dict], list[str]]:
    """(manifest, status records of the complete shards, one line for each left out): the
    one completeness rule (store/complete.py `judge`) over every planned shard. A stale,
    corrupt or unfinished shard refuses (DamagedFileError for the first two, UsageError
    otherwise) in one line naming it and the fix, unless `complete_only`."""
    from ..store import complete
    from ..store.manifest import read_manifest

    complete.refuse_if_converting(dataset, "export")
    man = read_manifest(dataset)
    if man is None:
        raise UsageError(f"{dataset}: no manifest.json; is this a scenegen build output?")
    verdicts = complete.judge(dataset)
    left_out = [v.line() for v in verdicts if v.state != "complete"]
    if left_out and not complete_only:
        wrong = [v for v in verdicts if v.state in ("stale", "corrupt")]
        first = (wrong or [v for v in verdicts if v.state != "complete"])[0]
        cls = DamagedFileError if wrong else UsageError
        raise cls(f"{dataset}: {len(left_out)} of {len(verdicts)} shards are not complete "
                  f"({first.line()}{'; ...' if len(left_out) > 1 else ''}); nothing exported: "
                  f"re-run the build command (it rebuilds them), then export again; or export "
                  f"what is complete with --complete-only (the export record lists what it "
                  f"leaves out)")
    done = [v.record for v in verdicts if v.state == "complete"]
    if not done:
        raise UsageError(f"{dataset}: no shard is complete ({left_out[0] if left_out else 'none planned'}"
                         f"); nothing to export: re-run the build command, then export again")
    return man, done, left_out


def dataset_identity(man: dict, models_rows: list[dict]) -> str:
    """What makes two builds the same dataset: the config hash and the catalog's fingerprints
    (a build with more scenes of the same recipe is the same dataset, grown)."""
    from ..store.built_from import CatalogState

    cat = CatalogState(models_rows)
    blob = json.dumps({"config_hash": man.get("config_hash"), "models": cat.pool,
                       "prints": cat.prints}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_record(folder: Path) -> dict | None:
    """An export folder's RECORD, or None where there is none (or it is unreadable)."""
    try:
        doc = json.loads((folder / RECORD).read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def lock_name(dest: Path) -> str:
    """DEST's writer lock: a file beside DEST, so that the final rename leaves it in place."""
    return f".{dest.name}.scenegen-writer.lock"


def partial_path(dest: Path, pid: int | None = None) -> Path:
    return dest.parent / f".{dest.name}.partial-{os.getpid() if pid is None else pid}"


def _aside_path(dest: Path) -> Path:
    return dest.parent / f".{dest.name}.old-{os.getpid()}"


def _leftovers(dest: Path, kind: str) -> list[Path]:
    return sorted(dest.parent.glob(f".{dest.name}.{kind}-*"), key=lambda p: p.stat().st_mtime)


def publish(dataset: str | Path, dest: str | Path, exporter: Exporter, *, force: bool = False,
            wait: bool = False, complete_only: bool = False) -> Any:
    """Write DEST from DATASET through `exporter` under the rules of the module docstring;
    returns what `exporter.write` returns.

    DEST holding an export of another dataset or format is refused unless `force` (then
    it is replaced); a non-resumable exporter refuses any existing DEST unless `force`."""
    from ..store import locks

    dataset, dest = Path(dataset), Path(dest)
    check_dest(dataset, dest)
    man, shards, left_out = complete_shards(dataset, complete_only)
    source = Source(dataset, man, shards, left_out, "")
    source.identity = dataset_identity(man, source.asset_rows(paths.MODELS))
    if exporter.check is not None:
        exporter.check(source)
    with locks.hold(dest.parent, f"scenegen export {exporter.name}", name=lock_name(dest),
                    wait=wait, guards=dest):
        _recover(dest)
        start = _starting_point(dest, exporter, source.identity, force)
        tmp = partial_path(dest)
        shutil.rmtree(tmp, ignore_errors=True)
        for old in _leftovers(dest, "partial"):
            if old == start:
                os.rename(old, tmp)  # a stopped export of this dataset: resumed
            else:
                shutil.rmtree(old, ignore_errors=True)
        if start == dest:
            _link_tree(dest, tmp)
        tmp.mkdir(parents=True, exist_ok=True)
        pause_point("export-locked")  # tests: a second export raced here
        try:
            result = exporter.write(source, tmp)
        except BaseException:
            if not exporter.resumable or read_record(tmp) is None:  # nothing to resume
                shutil.rmtree(tmp, ignore_errors=True)
            raise
        _replace(tmp, dest)
        return result


def _recover(dest: Path) -> None:
    """An export stopped between its two final renames left DEST absent and the last
    export aside: put it back (under the lock, no other export is running)."""
    aside = _leftovers(dest, "old")
    if aside and not dest.exists():
        os.rename(aside.pop(), dest)
    for old in aside:
        shutil.rmtree(old, ignore_errors=True)


def _starting_point(dest: Path, exporter: Exporter, identity: str, force: bool) -> Path | None:
    """What the export starts from: the newest stopped export of this dataset and format
    (a partial folder), DEST itself, or nothing (None). Refuses a DEST that holds files but
    no export, and one that holds another export unless `force`."""
    rec = read_record(dest) if dest.is_dir() else None
    if rec is None and dest.is_dir() and any(dest.iterdir()):
        raise UsageError(f"{dest}: holds files that are not a scenegen export (no {RECORD}); "
                         f"give an empty or new DEST (an export replaces DEST whole; remove "
                         f"the folder yourself to use that name)")
    ours = rec is not None and rec.get("identity") == identity and \
        rec.get("format", exporter.name) == exporter.name
    if rec is not None and not force:
        if not ours:
            raise UsageError(f"{dest}: holds the export of another dataset or format "
                             f"({rec.get('format', 'bop')} of {rec.get('dataset')}, config "
                             f"{rec.get('config_hash')}); give another DEST, or --force to "
                             f"replace it")
        if not exporter.resumable:
            raise UsageError(f"{dest}: exists (an earlier export of this dataset); give another "
                             f"DEST, or --force to replace it")
    if not exporter.resumable:
        return None
    for part in reversed(_leftovers(dest, "partial")):
        prec = read_record(part)
        if prec is not None and prec.get("identity") == identity and \
                prec.get("format", exporter.name) == exporter.name:
            return part
    return dest if ours else None


def _link_tree(src: Path, dst: Path) -> None:
    """DST as a copy of SRC made of hard links (a copy where the file system has none)."""
    def link(a, b):
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link,
                    ignore=shutil.ignore_patterns(".*.tmp*"))


def _replace(tmp: Path, dest: Path) -> None:
    """TMP renamed to DEST; an existing DEST renamed aside first and then removed."""
    if dest.exists():
        aside = _aside_path(dest)
        os.rename(dest, aside)
        pause_point("export-swap")  # tests: stopped between the two renames
        os.rename(tmp, dest)
        shutil.rmtree(aside, ignore_errors=True)
    else:
        os.rename(tmp, dest)
