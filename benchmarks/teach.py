"""What the data teaches: recipes built, the paper's network trained on each with the
symmetry-aware and the naive margin from several seeds, scored on objects no training set
holds (R@20, R@40, d_rot,avg of the top 5 % of 80 views, symmetry-aware; each test set's
chance level). The logic is scenegen/learn/bench.py; this is its command line.

    python benchmarks/teach.py --quick                  # 1 recipe, under 30 min here
    python benchmarks/teach.py                          # the headline table (README)
    python benchmarks/teach.py --presets                # train sets at each render preset
    python benchmarks/teach.py --test my_ds/:split.json # also score on your own dataset
    python benchmarks/teach.py --train-models cad/      # also train on your own CAD folder
    python benchmarks/teach.py --clean                  # remove ROOT (builds, results)

Every build and training is kept under --root (default /tmp/scenegen-teach): a stopped run
resumes, a second run reuses what it built and trained. The run prints where that is and
how big it is at the end; --clean removes it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from scenegen.learn import bench  # noqa: E402


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())


def plot(doc: dict, path: Path) -> None:
    """R@20 on the unseen families against the training parts, per look and margin, the
    seeds' range as error bars (docs/teach.png)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    tests = [t for t in doc["tests"] if t.startswith("unseen-families")]
    for ax, test in zip(axes, tests[:1] + [t for t in doc["tests"] if t.startswith("held-out")][:1]):
        for look, colour in (("paper", "tab:blue"), ("varied", "tab:orange")):
            for margin, style in (("symmetry-aware", "-o"), ("naive", "--s")):
                pts = []
                for row in doc["table"]:
                    name = row["recipe"]
                    if (row["test"] != test or row["margin"] != margin
                            or not name.startswith(look + "-") or not name.split("-")[1].isdigit()
                            or len(name.split("-")) != 2):
                        continue
                    s = row["all:R@20"]
                    pts.append((doc["recipes"][name]["recipe"]["catalog"]["parts"], s))
                if not pts:
                    continue
                pts.sort(key=lambda p: p[0])
                x = [p[0] for p in pts]
                y = [100 * p[1]["mean"] for p in pts]
                err = [[100 * (p[1]["mean"] - p[1]["min"]) for p in pts],
                       [100 * (p[1]["max"] - p[1]["mean"]) for p in pts]]
                ax.errorbar(x, y, yerr=err, fmt=style, color=colour, capsize=3,
                            label=f"{look}, {margin}")
        ch = 100 * doc["tests"][test]["chance"]["all"]["R@20"]
        ax.axhline(ch, color="grey", lw=1, ls=":", label=f"chance {ch:.1f}")
        ax.set_xscale("log")
        ax.set_xlabel("training parts (same crop budget)")
        ax.set_title(f"test: {test}")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("R@20 (%), mean and range over seeds")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"What the data teaches ({doc['date']}, {doc['machine']['cores']} cores, "
                 f"{doc['machine']['device']})")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def examples(root: Path, settings, recipe, test, path: Path, n: int = 12) -> None:
    """What one network (symmetry-aware margin, the first seed) gets right and wrong on a test
    set, as the paper's figures show it: per row the crop, the depth view nearest its pose
    (symmetry-aware), the network's top-4 views (the best match framed green when under 20
    degrees, red else) and that best match's d_rot; rows from the worst to the best of `n`
    crops drawn at random."""
    import cv2
    import numpy as np

    from scenegen.learn import network, scoring

    test_set = bench.load_set(bench.build(root, test, progress=lambda m: None), settings,
                              test.crops)
    result = bench.result_path(root, recipe.name, "symmetry-aware", settings.seeds[0])
    if not result.with_suffix(".pt").exists():  # scored by an older run: train it again
        result.unlink(missing_ok=True)
        import dataclasses

        bench.run(root, [recipe], [test], dataclasses.replace(settings, seeds=settings.seeds[:1]),
                  progress=lambda m: None)
    net = bench.trained_net(root, recipe.name, "symmetry-aware", settings.seeds[0],
                            settings.size)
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
        row = [tile(test_set.rgb[r], text=test_set.models[m][:14]),
               tile(views[np.argmin(deg[r])], (255, 255, 255), "nearest")]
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("/tmp/scenegen-teach"))
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--quick", action="store_true", help="1 recipe, 2 test sets, 2 seeds")
    which.add_argument("--presets", action="store_true",
                       help="train sets rendered at preview, default, default with crop "
                            "cameras and the cheaper denoiser, and baseline")
    ap.add_argument("--recipes", help="comma-separated recipe names of the chosen table")
    ap.add_argument("--test", action="append", default=[], metavar="DATASET[:SPLIT_FILE]",
                    help="a scenegen dataset to score on too (its split file's test models)")
    ap.add_argument("--train-models", action="append", default=[], metavar="DIR[:LABELS]",
                    help="a folder of CAD files to build and train on too (a symmetry-labels "
                         "JSON, else the ingest estimates the labels); paper look, preview, "
                         "--crops crops")
    ap.add_argument("--seeds", type=_positive, help="training seeds (default 3; --quick 2)")
    ap.add_argument("--steps", type=_positive, help="training steps (default 600; --quick 500)")
    ap.add_argument("--val-fraction", type=_fraction, default=0.0,
                    help="hold this fraction of each training set's parts out as validation "
                         "and stop by the paper's rule (--steps at most; off by default)")
    ap.add_argument("--crops", type=_positive, help="crop budget of every train recipe")
    ap.add_argument("--workers", type=_positive, help="build workers (default: one per core)")
    ap.add_argument("--json", type=Path, help="write the figures here too")
    ap.add_argument("--plot", type=Path, help="write the R@20-against-parts figure here (PNG)")
    ap.add_argument("--examples", type=Path, metavar="PNG",
                    help="draw what the first train recipe's network gets right and wrong on "
                         "the first test set (crop, nearest view, its top-4 views)")
    ap.add_argument("--clean", action="store_true", help="remove --root and stop")
    args = ap.parse_args(argv)
    if args.clean:
        shutil.rmtree(args.root, ignore_errors=True)
        print(f"removed {args.root}")
        return 0
    try:
        import torch  # noqa: F401
    except ImportError:
        print("benchmarks/teach.py needs PyTorch: pip install torch==2.13.0 (a CPU build)",
              file=sys.stderr)
        return 2
    recipes, tests = (bench.quick() if args.quick else bench.presets() if args.presets
                      else bench.headline())
    if args.recipes:
        names = args.recipes.split(",")
        unknown = sorted(set(names) - {r.name for r in recipes})
        if unknown:
            print(f"--recipes: unknown {', '.join(unknown)}; this table has "
                  f"{', '.join(r.name for r in recipes)}", file=sys.stderr)
            return 2
        recipes = [r for r in recipes if r.name in names]
    if args.crops:
        import dataclasses

        recipes = [dataclasses.replace(r, crops=args.crops) for r in recipes]
    names = {r.name for r in [*recipes, *tests]}

    def unique(name: str) -> str:
        base, i = name, 2
        while name in names:
            name, i = f"{base}-{i}", i + 1
        names.add(name)
        return name

    for spec in args.train_models:
        folder, _, labels = spec.partition(":")
        if not Path(folder).is_dir():
            print(f"--train-models {spec}: no folder {folder}", file=sys.stderr)
            return 2
        if labels and not Path(labels).is_file():
            print(f"--train-models {spec}: no labels file {labels}", file=sys.stderr)
            return 2
        cat = bench.Catalog(folder=str(Path(folder).resolve()),
                            labels_file=str(Path(labels).resolve()) if labels else None,
                            labels="exact" if labels else "estimated")
        recipes.append(bench.Recipe(unique(f"models-{Path(folder).resolve().name}"), cat,
                                    crops=args.crops or bench.Recipe.crops))
    for spec in args.test:
        ds, _, split = spec.partition(":")
        if not (Path(ds) / "manifest.json").exists():
            print(f"--test {spec}: {ds} is no scenegen dataset (no manifest.json)", file=sys.stderr)
            return 2
        if split and not Path(split).is_file():
            print(f"--test {spec}: no split file {split}", file=sys.stderr)
            return 2
        tests.append(bench.Recipe(unique(f"user-{Path(ds).resolve().name}"), dataset=ds,
                                  split_file=split or None, split="test" if split else None))
    seeds = args.seeds or (2 if args.quick else 3)
    steps = args.steps or (500 if args.quick else 600)
    if not 0.0 <= args.val_fraction < 1.0:
        print(f"--val-fraction {args.val_fraction}: from 0 to under 1", file=sys.stderr)
        return 2
    settings = bench.Settings(seeds=tuple(range(seeds)), steps=steps,
                              val_fraction=args.val_fraction, patience=3)
    t0 = time.perf_counter()
    doc = bench.run(args.root, recipes, tests, settings, workers=args.workers,
                    progress=lambda m: print(m, flush=True))
    doc["wall_s"] = round(time.perf_counter() - t0, 1)
    doc["command"] = "python benchmarks/teach.py " + " ".join(sys.argv[1:] if argv is None else argv)
    print()
    print(bench.format_table(doc))
    print()
    for line in bench.findings(doc):
        print(line)
    print(f"\nstages (s): {doc['stages_s']}; wall {doc['wall_s']} s")
    if args.plot:
        plot(doc, args.plot)
    if args.examples:
        examples(args.root, settings, recipes[0], tests[0], args.examples)
        (args.root / "teach.json").write_text(json.dumps(doc, indent=1, default=float))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1, default=float))
    print(f"kept for the next run: {args.root} ({_size(args.root) / 1e9:.2f} GB: builds and "
          f"results); remove it with python benchmarks/teach.py --clean --root {args.root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
