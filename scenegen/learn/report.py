"""The recipe benchmark's report: a run's figures as a table (mean and range over the
seeds, all crops and the symmetric and asymmetric ones apart), the table a person reads
(R@20 over its floor, chance and ceiling), and the findings against issue 60's targets.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .recipes import Train


def _spread(values: list[float]) -> dict:
    v = [x for x in values if x == x]
    if not v:
        return {"mean": float("nan"), "min": float("nan"), "max": float("nan"), "n": 0}
    return {"mean": float(np.mean(v)), "min": float(min(v)), "max": float(max(v)), "n": len(v)}


def table(runs: list[dict], plan: list[Train], recipes_info: dict) -> list[dict]:
    """One row per train row group x test set x margin: each metric's mean and range over
    the seeds, for all test crops and for the symmetric and asymmetric ones apart."""
    rows = []
    for t in plan:
        name = t.name()
        for test in ["train", *[s.name for s in t.tests]]:
            for margin in t.margins:
                mine = [x for x in runs if x["recipe"] == name and x["margin"] == margin]
                row = {"recipe": name, "test": test, "margin": margin, "seeds": len(mine),
                       "test_build": recipes_info[name]["tests"].get(test),
                       "input": recipes_info[name].get("input"),
                       "core_hours": recipes_info[name]["core_hours"]}
                fl = recipes_info[name].get("floors", {}).get(test)
                if fl is not None:  # the floors' R@20: all, symmetric, asymmetric crops
                    row["floors"] = {f: {p: fl[f][p]["R@20"] for p in fl[f]}
                                     for f in ("blind", "per-part") if f in fl}
                    if "chance" in fl:  # at the learner's k (1 for a rotation regressor)
                        row["chance"] = {p: fl["chance"][p]["R@20"] for p in fl["chance"]}
                for part in ("all", "symmetric", "asymmetric"):
                    for m in ("R@20", "R@40", "d_rot_avg"):
                        row[f"{part}:{m}"] = _spread([x["scores"][test][part][m] for x in mine])
                rows.append(row)
    return rows


def _input_of(doc: dict, row: dict) -> str:
    """A row's input in a table made before rows named it: from its learner (every mask
    then was the renderer's exact one)."""
    lr = (doc.get("recipes", {}).get(row["recipe"]) or {}).get("learner") or {}
    if "mask" not in lr:
        return "-"
    return f"rgb+{lr.get('mask_source', 'exact')}-mask" if lr["mask"] else "rgb"


def _over(row: dict, fl: dict, part: str) -> str:
    s = row[f"{part}:R@20"]
    if not s["n"] or fl[part] != fl[part]:
        return "-"
    return f"{100 * (s['mean'] - fl[part]):+.1f}"


def _info(doc: dict, row: dict) -> dict | None:
    return doc["tests"].get(row.get("test_build") or row["test"])


def format_table(doc: dict) -> str:
    """The table a person reads: R@ in percent, mean [min-max] over the seeds, each test
    set's chance level and ceiling, and R@20 over chance."""
    def cell(s, pct=True):
        if s["n"] == 0:
            return "-"
        f = 100.0 if pct else 1.0
        return f"{f * s['mean']:.1f} [{f * s['min']:.1f}-{f * s['max']:.1f}]"

    head = ("| train | input | test set | labels | R@20 | over its floor (sym / asym) | floor "
            "R@20 | over chance | R@40 | d_rot,avg | R@20 symmetric | R@20 asymmetric | "
            "chance R@20 (sym / asym) | ceiling R@20 | train core-h |")
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for row in doc["table"]:
        info = _info(doc, row)
        if row["test"] == "train" or info is None:
            continue
        ch = ({p: {"R@20": v} for p, v in row["chance"].items()} if "chance" in row
              else info["chance"])
        over = row["all:R@20"]["mean"] - ch["all"]["R@20"]
        fname, fl = floor_of(row)
        if fl is None:
            over_floor, floor_cell = "-", "-"
        else:
            over_floor = " / ".join(
                f"{100 * (row[f'{p}:R@20']['mean'] - fl[p]):+.1f}" if row[f"{p}:R@20"]["n"]
                and fl[p] == fl[p] else "-" for p in ("all", "symmetric", "asymmetric"))
            over_floor = over_floor.replace(" / ", " (", 1) + ")"
            floor_cell = f"{100 * fl['all']:.1f} ({fname})"
        lines.append(
            f"| {row['recipe']} | {row.get('input') or _input_of(doc, row)} | {row['test']} | "
            f"{row['margin']} | "
            f"{cell(row['all:R@20'])} | {over_floor} | {floor_cell} | "
            f"{100 * over:+.1f} | {cell(row['all:R@40'])} | "
            f"{cell(row['all:d_rot_avg'], False)} | "
            f"{cell(row['symmetric:R@20'])} | {cell(row['asymmetric:R@20'])} | "
            f"{100 * ch['all']['R@20']:.1f} ({100 * ch['symmetric']['R@20']:.1f} / "
            f"{100 * ch['asymmetric']['R@20']:.1f}) | "
            f"{100 * info['ceiling']['all']['R@20']:.1f} | {row['core_hours']:.3f} |")
    return "\n".join(lines)


def floor_of(row: dict) -> tuple[str | None, dict | None]:
    """(name, {part: R@20}) of the floor a row is judged against: the per-part blind floor
    for seen parts (the network knows the part), the blind floor elsewhere."""
    fl = row.get("floors") or {}
    for name in ("per-part", "blind"):
        if name in fl:
            return name, fl[name]
    return None, None


# R@20 over each test set's floor (`floor_of`), mean of the seeds (issue 60's targets): the
# headline's, and the quick run's
TARGETS = {"seen-parts": 0.15, "held-out-parts": 0.15, "unseen-families": 0.15}
QUICK_TARGETS = {"seen-parts": 0.10, "held-out-parts": 0.10, "unseen-families": 0.15}


def findings(doc: dict, targets: dict | None = None, judged: set | None = None) -> list[str]:
    """The targets and the paper's claims, read off the table: one line each, with the
    numbers that decide it. `targets` (TARGETS, QUICK_TARGETS) are judged on the rows
    named in `judged` (None: every row); no `targets`, no verdicts."""
    rows = {(x["recipe"], x["test"], x["margin"]): x for x in doc["table"]}
    out = []
    for (name, test, margin), row in rows.items():
        info = _info(doc, row)
        if test == "train" or info is None or margin != "symmetry-aware":
            continue
        kind = test.rsplit("-", 1)[0]
        judge = targets is not None and kind in targets and (judged is None or name in judged)
        line = _floor_line(name, test, row, info, targets[kind] if judge else None)
        if line is not None:
            out.append(line)
        nv = rows.get((name, test, "naive"))
        if nv is not None and info["symmetric_crops"] and kind in ("seen-parts",
                                                                    "held-out-parts"):
            out.append(_labels_line(name, test, row, nv))
    return out + _fit_lines(doc)


def _floor_line(name: str, test: str, row: dict, info: dict, target: float | None):
    """A row's R@20 over its floor (and its `target`'s verdict), or None without either."""
    a = row["all:R@20"]
    c = row["chance"]["all"] if "chance" in row else info["chance"]["all"]["R@20"]
    fname, fl = floor_of(row)
    if not a["n"] or fl is None:
        return None
    ok = target is not None and a["mean"] - fl["all"] >= target
    verdict = (f"; target +{100 * target:.0f}: {'met' if ok else 'NOT met'}"
               if target is not None else "")
    beats = "beats" if a["min"] > fl["all"] else "does NOT beat"
    return (f"{name} ({row.get('input')}) on {test}: R@20 {100 * a['mean']:.1f} "
            f"[{100 * a['min']:.1f}-{100 * a['max']:.1f}] is "
            f"{100 * (a['mean'] - fl['all']):+.1f} over the {fname} floor "
            f"{100 * fl['all']:.1f} (its range {beats} it; symmetric "
            f"{_over(row, fl, 'symmetric')}, asymmetric {_over(row, fl, 'asymmetric')}"
            f"; chance {100 * c:.1f}{verdict})")


def _labels_line(name: str, test: str, row: dict, nv: dict) -> str:
    """Symmetry-aware against naive labels on a test set's symmetric parts."""
    sa, na = row["symmetric:R@20"], nv["symmetric:R@20"]
    verdict = "beats" if sa["min"] > na["max"] else "does not beat"
    apart = ("ranges apart" if sa["min"] > na["max"] or na["min"] > sa["max"]
             else "ranges overlap")
    return (f"{name} on {test}, symmetric parts: symmetry-aware "
            f"{100 * sa['mean']:.1f} [{100 * sa['min']:.1f}-{100 * sa['max']:.1f}] "
            f"{verdict} naive {100 * na['mean']:.1f} [{100 * na['min']:.1f}-"
            f"{100 * na['max']:.1f}] ({apart})")


def _fit_lines(doc: dict) -> list[str]:
    """Each recipe's R@20 on its own training crops (symmetry-aware)."""
    out = []
    for name in doc["recipes"]:
        fits = [x for x in doc["runs"] if x["recipe"] == name and x["margin"] == "symmetry-aware"]
        if fits:
            tr = _spread([x["scores"]["train"]["all"]["R@20"] for x in fits])
            out.append(f"{name}: its own training crops R@20 {100 * tr['mean']:.1f} "
                       f"[{100 * tr['min']:.1f}-{100 * tr['max']:.1f}] (symmetry-aware): what "
                       f"it fits, against what it generalises above")
    return out
