"""What a cluster ingest's chunk plan (OUT/ingest/plan.json, pipeline/jobs/chunks.py) promised:
the models folder, the hand labels and every catalog option its chunks read the files with.

The merge is the plain ingest into OUT with those same options: every file is then a cache
hit, so the catalog is the chunks' work. `merge_command` is that command with every option
written out; a plain ingest into OUT (`models ingest`, or `plan` / `build --models`) while a
plan is not merged yet must use the plan's options, or is refused naming both values (it
would read every file again with others and throw the chunks' work away). Once a merge has
run, the plan is marked merged and OUT takes any options again.
"""

from __future__ import annotations

import json
import shlex
import time
from pathlib import Path

from ..errors import UsageError
from . import paths
from .manifest import atomic_write_text


def pending(out: Path) -> dict | None:
    """OUT's chunk plan when there is one that no merge has run on yet (or None)."""
    try:
        doc = json.loads(paths.ingest_plan_path(out).read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and not doc.get("merged") else None


def options(models_dir: Path, catalog: dict, labels, defaults: dict | None = None) -> dict:
    """What a chunk plan records of the options its files are read with: the folder, the
    labels, every catalog option (`catalog`, a CatalogConfig as a dict) and, given the
    `defaults`, the --set words of those that differ (what the merge command carries)."""
    sets = [f"catalog.{k}={json.dumps(v) if isinstance(v, bool) else v}"
            for k, v in sorted(catalog.items()) if defaults is not None and defaults.get(k) != v]
    return {"models_dir": str(Path(models_dir).resolve()),
            "labels": str(Path(labels).resolve()) if labels else None,
            "catalog": dict(catalog), "merge_sets": sets}


def merge_command(plan: dict, out) -> str:
    """The plain ingest that merges a chunk plan's results (every file a cache hit), with
    every option that differs from the defaults written out."""
    words = ["scenegen", "models", "ingest", plan["models_dir"], "--out", str(out)]
    if plan.get("labels"):
        words += ["--labels", plan["labels"]]
    for s in plan.get("merge_sets", []):
        words += ["--set", s]
    return " ".join(shlex.quote(w) for w in words)


def refuse_other_options(plan: dict, out: Path, mine: dict) -> None:
    """UsageError when this ingest into OUT (`mine`: its `options`) would not read the files
    as OUT's unmerged chunk plan did (another folder, labels or catalog option), naming both
    values and the merge command. A plan of an older scenegen, which recorded no catalog
    options, is not judged."""
    if "catalog" not in plan:
        return
    diffs = [f"models folder {plan['models_dir']} planned, {mine['models_dir']} given"
             ] if mine["models_dir"] != plan["models_dir"] else []
    if mine["labels"] != plan.get("labels"):
        diffs.append(f"--labels {plan.get('labels')} planned, {mine['labels']} given")
    for key, value in sorted(plan["catalog"].items()):
        if mine["catalog"].get(key) != value:
            diffs.append(f"catalog.{key} = {value!r} planned, {mine['catalog'].get(key)!r} given")
    if diffs:
        raise UsageError(f"{out}: its cluster ingest plan ({paths.INGEST}/plan.json) read the "
                         f"files with other options ({'; '.join(diffs[:3])}"
                         f"{'; ...' if len(diffs) > 3 else ''}): this ingest would read every "
                         f"file again and drop the chunks' work. Merge as planned: "
                         f"{merge_command(plan, out)} (or delete {paths.INGEST}/plan.json to "
                         f"ingest with other options)")


def mark_merged(out: Path, plan: dict) -> None:
    """The plan recorded as merged (the caller holds OUT's writer lock)."""
    plan = {**plan, "merged": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    atomic_write_text(paths.ingest_plan_path(out), json.dumps(plan, indent=1, sort_keys=True))
