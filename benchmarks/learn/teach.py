"""What the data teaches: recipes built, a pose network trained on each (scenegen.learn's
default learner, or each of learners.LEARNERS) with the symmetry-aware and the naive labels
from several seeds, scored on four kinds of test set (the training parts in unseen scenes,
held-out parts of the trained families, parts of unseen families, your own dataset), each
with its exact chance level and ceiling: R@20, R@40, d_rot,avg of the top 5 % of 80 views,
symmetry-aware. The logic is scenegen/learn/ (recipes.py, builds.py, runs.py, report.py); this is its
command line.

    python benchmarks/learn/teach.py --quick                  # 300 parts, under 30 min here
    python benchmarks/learn/teach.py                          # the headline table (README)
    python benchmarks/learn/teach.py --learners               # every learner choice, 3 seeds
    python benchmarks/learn/teach.py --presets                # train sets at each render preset
    python benchmarks/learn/teach.py --inputs                 # RGB, exact mask, detector-like mask
    python benchmarks/learn/teach.py --regression             # one rotation regressed (6D head)
    python benchmarks/learn/teach.py --curves                 # R@20 against crops and against parts
    python benchmarks/learn/teach.py --test my_ds/:split.json # also score on your own dataset
    python benchmarks/learn/teach.py --test-models cad/:labels.json  # your CAD, built our way
    python benchmarks/learn/teach.py --train-models cad/      # also train on your own CAD folder
    python benchmarks/learn/teach.py --report R.json --plot P.png  # a run's table, again
    python benchmarks/learn/teach.py --clean                  # remove ROOT (builds, results)

Every build and training is kept under --root (default /tmp/scenegen-teach): a stopped run
resumes, a second run reuses what it built and trained. The run prints where that is and
how big it is at the end; --clean removes it.

Last result: benchmarks/results/teach-headline-2026-12-25.json,
benchmarks/results/teach-quick-2026-12-25.json, benchmarks/results/teach-inputs-2026-12-25.json,
benchmarks/results/teach-regression-2026-12-25.json, benchmarks/results/teach-looks-2026-12-25.json,
benchmarks/results/teach-families-2026-12-25.json, benchmarks/results/teach-prior-2026-12-25.json,
benchmarks/results/teach-curves-2026-12-25.json, benchmarks/results/teach-presets-2026-12-25.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run from a checkout

from scenegen.learn import builds, recipes, report, runs  # noqa: E402

REFERENCE = Path(__file__).resolve().parents[1] / "render" / "reference_workload.py"


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())


def plot(doc: dict, path: Path, targets: dict | None = None) -> None:
    """R@20 over each test set's floor (the per-part blind floor for seen parts, the blind
    floor elsewhere: report.floor_of), one bar group per train row (mean and the seeds'
    range), for all crops and for the symmetric and asymmetric ones apart; `targets` (the
    table's, where it has them) as dotted lines (e.g. docs/teach_quick.png)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in doc["table"] if r["test"] != "train" and report.floor_of(r)[1] is not None]
    tests = list(dict.fromkeys(r["test"] for r in rows))
    groups = list(dict.fromkeys((r["recipe"], r["margin"]) for r in rows))
    fig, axes = plt.subplots(1, 3, figsize=(max(12, 1.6 * len(tests) * max(1, len(groups))),
                                            4.5), sharey=True)
    width = 0.8 / max(1, len(groups))
    for ax, part in zip(axes, ("all", "symmetric", "asymmetric")):
        for g, (name, margin) in enumerate(groups):
            xs, ys, lo, hi = [], [], [], []
            for i, test in enumerate(tests):
                row = next((r for r in rows if (r["recipe"], r["margin"], r["test"]) ==
                            (name, margin, test)), None)
                if row is None or not row[f"{part}:R@20"]["n"]:
                    continue
                f = report.floor_of(row)[1][part]
                if f != f:
                    continue
                s = row[f"{part}:R@20"]
                xs.append(i + (g - (len(groups) - 1) / 2) * width)
                ys.append(100 * (s["mean"] - f))
                lo.append(100 * (s["mean"] - s["min"]))
                hi.append(100 * (s["max"] - s["mean"]))
            ax.bar(xs, ys, width * 0.95, yerr=[lo, hi], capsize=2,
                   label=f"{name} ({margin}, {next(r['input'] for r in rows if r['recipe'] == name)})")
        if part == "all" and targets:
            for kind, target in targets.items():
                for i, t in enumerate(tests):
                    if t.startswith(kind):
                        ax.hlines(100 * target, i - 0.45, i + 0.45, colors="black",
                                  linestyles=":", lw=1)
        ax.axhline(0, color="grey", lw=0.8)
        ax.set_xticks(np.arange(len(tests)), tests, rotation=15, fontsize=8)
        ax.set_title(f"{part} crops", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("R@20 over its floor (points)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"What the data teaches ({doc['date']}, {doc['machine']['cores']} cores, "
                 f"{doc['machine']['device']}); floor: per-part blind on seen parts, blind elsewhere"
                 + ("; dotted: targets" if targets else ""), fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def curve_plot(doc: dict, path: Path) -> None:
    """`--curves`: R@20 over each test set's floor against the training crops (300 parts)
    and against the training parts (6,000 crops), one line per test set, the seeds' range
    as a band, all crops (solid) and symmetric crops (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in doc["table"] if r["test"] != "train" and report.floor_of(r)[1] is not None]
    tests = list(dict.fromkeys(r["test"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, prefix, what in ((axes[0], "crops-", "training crops (300 parts)"),
                             (axes[1], "parts-", "training parts (6,000 crops)")):
        for i, test in enumerate(tests):
            for part, style in (("all", "-"), ("symmetric", "--")):
                pts = []
                for r in rows:
                    if r["recipe"].startswith(prefix) and r["test"] == test \
                            and r[f"{part}:R@20"]["n"]:
                        f, sp = report.floor_of(r)[1][part], r[f"{part}:R@20"]
                        pts.append((int(r["recipe"][len(prefix):]), 100 * (sp["mean"] - f),
                                    100 * (sp["min"] - f), 100 * (sp["max"] - f)))
                if not pts:
                    continue
                x, y, lo, hi = zip(*sorted(pts))
                line, = ax.plot(x, y, style, marker="o", color=f"C{i}",
                                label=f"{test} ({part})")
                ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.12)
        if ax.lines:
            ax.set_xscale("log")
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "not run yet", ha="center", transform=ax.transAxes)
        ax.set_xlabel(what)
        ax.axhline(0, color="grey", lw=0.8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("R@20 over its floor (points)")
    fig.suptitle(f"How much data ({doc['date']}, {doc['machine']['cores']} cores); floor: "
                 f"per-part blind on seen parts, blind elsewhere; band: the seeds' range",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def examples(root: Path, settings, train: recipes.Train, spec: recipes.TestSet, path: Path,
             n: int = 12) -> None:
    """What one network (symmetry-aware labels, the first seed) gets right and wrong on a
    test set, as the paper's figures show it: per row the crop, the depth view nearest its
    pose (symmetry-aware), the network's top-4 views (the best match framed green when
    under 20 degrees, red else) and that best match's d_rot; rows from the worst to the best
    of `n` crops drawn at random."""
    import cv2
    import numpy as np

    from scenegen.learn import network, scoring

    learner = runs.learner_of(train, settings)
    test_set = runs.load_set(builds.build(root, spec.recipe(train.recipe), progress=lambda m: None),
                              learner, settings, spec.crops)
    net = runs.trained_net(root, train, settings, "symmetry-aware", settings.seeds[0])
    scores = network.predict(net, test_set)
    deg = np.degrees(test_set.sym_dist)
    k = scoring.top_k(deg.shape[1])
    rows = np.random.default_rng(0).choice(len(test_set), min(n, len(test_set)), replace=False)
    best = scoring.best_match(scores[rows], deg[rows], k)
    cell = 96

    def tile(img, colour=None, text=None):
        img = np.asarray(img, dtype=np.float32)
        img = np.repeat(img[None], 3, 0) if img.ndim == 2 else img
        out = cv2.resize((255 * np.clip(np.moveaxis(img, 0, -1), 0, 1)).astype(np.uint8),
                         (cell, cell), interpolation=cv2.INTER_NEAREST)
        if colour is not None:
            cv2.rectangle(out, (1, 1), (cell - 2, cell - 2), colour, 3)
        if text:
            cv2.putText(out, text, (4, cell - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 0), 1)
        return out

    lines = []
    for i in np.argsort(-best):
        r = rows[i]
        m = test_set.model[r]
        views = test_set.views[m, :, 0]
        top = np.argsort(-scores[r])[:k]
        hit = top[np.argmin(deg[r, top])]
        row = [tile(test_set.rgb[r], text=test_set.models[m][:14])]
        if test_set.mask is not None:
            row.append(tile(test_set.mask[r, 0], text="mask"))
        row.append(tile(views[np.argmin(deg[r])], (255, 255, 255), "nearest"))
        for v in top:
            row.append(tile(views[v], ((0, 200, 0) if deg[r, v] < 20 else (220, 0, 0))
                            if v == hit else None, f"{deg[r, v]:.0f} deg"))
        lines.append(np.concatenate(row, 1))
    grid = np.concatenate(lines, 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), grid[..., ::-1])


def _positive(text: str) -> int:
    """An argparse type: an integer of at least 1 (a count of seeds, steps, crops...)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: must be at least 1")
    return n


def _fraction(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= x < 1.0:
        raise argparse.ArgumentTypeError(f"{x}: must be in [0, 1)")
    return x


def reference_workload() -> dict:
    """This machine's reference workload (benchmarks/render/reference_workload.py), to set the
    table's seconds against another machine's."""
    import runpy

    sys.path.insert(0, str(REFERENCE.parents[1]))  # its `_common`
    try:
        return runpy.run_path(str(REFERENCE))["measure"](repeats=1)
    except Exception as exc:  # noqa: BLE001 (a figure to read, not one the table depends on: any
        # failure of it is printed in its place)
        return {"error": f"{type(exc).__name__}: {exc}"}


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("/tmp/scenegen-teach"))
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--quick", action="store_true",
                       help="300 parts, 6,000 crops, three test sets, 3 seeds (30 min here)")
    which.add_argument("--learners", action="store_true",
                       help="every learner of scenegen.learn.learners.LEARNERS on the quick "
                            "recipe, 3 seeds")
    which.add_argument("--inputs", action="store_true",
                       help="the quick recipe's network with RGB, RGB + the exact mask and RGB + "
                            "a detector-like mask, 3 seeds")
    which.add_argument("--regression", action="store_true",
                       help="a rotation regression learner (6D head) on the quick recipe, "
                            "symmetry-aware and naive loss, 3 seeds")
    which.add_argument("--presets", action="store_true",
                       help="train sets rendered at the learn, preview and default presets")
    which.add_argument("--curves", action="store_true",
                       help="how much data: 1,500 to 12,000 crops of 300 parts, and 6,000 crops "
                            "of 100 to 1,000 parts, 3 seeds")
    ap.add_argument("--recipes", help="comma-separated row names of the chosen table")
    ap.add_argument("--test", action="append", default=[], metavar="DATASET[:SPLIT_FILE]",
                    help="a scenegen dataset to score on too (its split file's test models)")
    ap.add_argument("--test-models", action="append", default=[], metavar="DIR[:LABELS]",
                    help="a folder of CAD files to score on too, built as the benchmark builds "
                         "its own test sets (learn preset, 3 + 1 cameras, 64 px crops, convex "
                         "hulls; a symmetry-labels JSON, else the ingest estimates the labels)")
    ap.add_argument("--train-models", action="append", default=[], metavar="DIR[:LABELS]",
                    help="a folder of CAD files to build and train on too (a symmetry-labels "
                         "JSON, else the ingest estimates the labels); paper look, learn "
                         "preset, --crops crops")
    ap.add_argument("--seeds", type=_positive, help="training seeds (default 3)")
    ap.add_argument("--steps", type=_positive, help="training steps (default: the learner's)")
    ap.add_argument("--val-fraction", type=_fraction, default=0.0,
                    help="hold this fraction of each training set's parts out as validation "
                         "and stop by the paper's rule (--steps at most; off by default)")
    ap.add_argument("--crops", type=_positive, help="crop budget of every train recipe")
    ap.add_argument("--workers", type=_positive, help="build workers (default: one per core)")
    ap.add_argument("--json", type=Path, help="write the figures here too")
    ap.add_argument("--plot", type=Path, help="write the R@20-over-the-floor figure here (PNG)")
    ap.add_argument("--examples", type=Path, metavar="PNG",
                    help="draw what the first row's network gets right and wrong on each of "
                         "its test sets (PNG, one per test set: NAME-TEST.png)")
    ap.add_argument("--report", type=Path, metavar="JSON",
                    help="print the table and findings of a run's JSON (a committed one) and "
                         "draw its --plot, training nothing")
    ap.add_argument("--clean", action="store_true", help="remove --root and stop")
    return ap


TABLES = ("quick", "learners", "inputs", "regression", "presets", "curves")  # else headline


def the_plan(args) -> list:
    """The chosen table's row groups, --recipes and --crops applied, with the user's
    datasets and CAD folders (--test, --test-models, --train-models) added; SystemExit(2)
    with a line naming the bad argument."""
    table = next((t for t in TABLES if getattr(args, t)), "headline")
    plan = getattr(recipes, table)()
    if args.recipes:
        names = args.recipes.split(",")
        unknown = sorted(set(names) - {t.name() for t in plan})
        if unknown:
            _refuse(f"--recipes: unknown {', '.join(unknown)}; this table has "
                    f"{', '.join(t.name() for t in plan)}")
        plan = [t for t in plan if t.name() in names]
    if args.crops:
        plan = [dataclasses.replace(t, recipe=dataclasses.replace(t.recipe, crops=args.crops))
                for t in plan]
    names = {t.name() for t in plan}

    def unique(name: str) -> str:
        base, i = name, 2
        while name in names:
            name, i = f"{base}-{i}", i + 1
        names.add(name)
        return name

    user_tests = [_dataset_test(spec, unique) for spec in args.test]
    for name, folder, labels in _folders("--test-models", args.test_models, unique):
        user_tests.append(recipes.models_test_set(name, folder, labels))
    for name, folder, labels in _folders("--train-models", args.train_models, unique):
        recipe = recipes.Recipe(name, recipes.folder_catalog(folder, labels),
                                crops=args.crops or recipes.Recipe.crops)
        plan.append(recipes.Train(recipe, (recipes.TestSet("seen-parts"),
                                           *(t for t in plan[0].tests if t.kind != "seen-parts"))))
    if user_tests:
        plan = [dataclasses.replace(t, tests=(*t.tests, *user_tests)) for t in plan]
    return plan


def _refuse(line: str):
    print(line, file=sys.stderr)
    raise SystemExit(2)


def _dataset_test(spec: str, unique):
    """--test DATASET[:SPLIT_FILE] as a test set."""
    ds, _, split = spec.partition(":")
    if not (Path(ds) / "manifest.json").exists():
        _refuse(f"--test {spec}: {ds} is no scenegen dataset (no manifest.json)")
    if split and not Path(split).is_file():
        _refuse(f"--test {spec}: no split file {split}")
    return recipes.TestSet("dataset", dataset=recipes.Recipe(
        unique(f"user-{Path(ds).resolve().name}"), dataset=ds, split_file=split or None,
        split="test" if split else None))


def _folders(flag: str, specs: list[str], unique) -> list[tuple[str, str, str | None]]:
    """(row name, folder, labels file or None) of each DIR[:LABELS] of `flag`."""
    out = []
    for spec in specs:
        folder, _, labels = spec.partition(":")
        if not Path(folder).is_dir():
            _refuse(f"{flag} {spec}: no folder {folder}")
        if labels and not Path(labels).is_file():
            _refuse(f"{flag} {spec}: no labels file {labels}")
        out.append((unique(f"models-{Path(folder).resolve().name}"), folder, labels or None))
    return out


def _targets(args, plan) -> tuple[dict | None, set | None]:
    """(targets, the rows they judge) of the chosen table: the quick run's on every row of
    --quick, --inputs and --regression (the quick recipe); the headline's on its main row
    (paper-1000); none on the other tables (their rows answer questions, not targets)."""
    if args.quick or args.inputs or args.regression:
        return report.QUICK_TARGETS, None
    table = next((t for t in TABLES if getattr(args, t)), "headline")
    if table == "headline" and any(t.name() == "paper-1000" for t in plan):
        return report.TARGETS, {"paper-1000"}
    return None, None


def _report_of(args) -> int:
    """--report JSON: the table, the findings and the plot of a finished run, from its JSON
    (the targets its own command judged)."""
    doc = json.loads(args.report.read_text())
    cmd = doc.get("command", "")
    if any(f in cmd.split() for f in ("--quick", "--inputs", "--regression")):
        targets, judged = report.QUICK_TARGETS, None
    elif "paper-1000" in doc["recipes"]:
        targets, judged = report.TARGETS, {"paper-1000"}
    else:
        targets, judged = None, None
    print(report.format_table(doc))
    print()
    for line in report.findings(doc, targets, judged):
        print(line)
    if args.plot:
        (curve_plot(doc, args.plot) if "--curves" in cmd.split() else plot(doc, args.plot, targets))
        print(f"plot: {args.plot}")
    return 0


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.report:
        return _report_of(args)
    if args.clean:
        shutil.rmtree(args.root, ignore_errors=True)
        print(f"removed {args.root}")
        return 0
    try:
        import torch  # noqa: F401
    except ImportError:
        print("benchmarks/learn/teach.py needs PyTorch: pip install torch==2.13.0 (a CPU build)",
              file=sys.stderr)
        return 2
    try:
        plan = the_plan(args)
    except SystemExit as exc:
        return int(exc.code)
    settings = runs.Settings(seeds=tuple(range(args.seeds or 3)), steps=args.steps,
                             val_fraction=args.val_fraction, patience=3)
    print(f"teach: {len(plan)} row group(s): {', '.join(t.name() for t in plan)}; under {args.root}",
          flush=True)
    t0 = time.perf_counter()
    doc = runs.run(args.root, plan, settings, workers=args.workers,
                   progress=lambda m: print(m, flush=True))
    doc["wall_s"] = round(time.perf_counter() - t0, 1)
    doc["command"] = "python benchmarks/learn/teach.py " + " ".join(sys.argv[1:] if argv is None else argv)
    doc["reference_workload"] = reference_workload()
    print()
    print(report.format_table(doc))
    print()
    targets, judged = _targets(args, plan)
    for line in report.findings(doc, targets, judged):
        print(line)
    print(f"\nstages (s): {doc['stages_s']}; wall {doc['wall_s']} s; reference workload "
          f"{doc['reference_workload']}")
    if args.plot:
        (curve_plot(doc, args.plot) if args.curves else plot(doc, args.plot, targets))
    if args.examples:
        for spec in plan[0].tests:
            out = args.examples.with_name(f"{args.examples.stem}-{spec.name}{args.examples.suffix}")
            examples(args.root, settings, plan[0], spec, out)
            print(f"examples: {out}")
    (args.root / "teach.json").write_text(json.dumps(doc, indent=1, default=float))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1, default=float))
    print(f"kept for the next run: {args.root} ({_size(args.root) / 1e9:.2f} GB: builds and "
          f"results); remove it with python benchmarks/learn/teach.py --clean --root {args.root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
