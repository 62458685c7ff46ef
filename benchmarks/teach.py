"""What the data teaches: recipes built, the paper's network trained on each with the
symmetry-aware and the naive margin from several seeds, scored on objects no training set
holds (R@20, R@40, d_rot,avg of the top 5 % of 80 views, symmetry-aware; each test set's
chance level). The logic is scenegen/learn/bench.py; this is its command line.

    python benchmarks/teach.py --quick                  # 2 recipes, about 30 min here
    python benchmarks/teach.py                          # the headline table (README)
    python benchmarks/teach.py --presets                # train sets at each render preset
    python benchmarks/teach.py --test my_ds/:split.json # also score on your own dataset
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("/tmp/scenegen-teach"))
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--quick", action="store_true", help="2 recipes, 1 test set, 2 seeds")
    which.add_argument("--presets", action="store_true",
                       help="train sets rendered at preview, default, default with crop "
                            "cameras and the cheaper denoiser, and baseline")
    ap.add_argument("--recipes", help="comma-separated recipe names of the chosen table")
    ap.add_argument("--test", action="append", default=[], metavar="DATASET[:SPLIT_FILE]",
                    help="a scenegen dataset to score on too (its split file's test models)")
    ap.add_argument("--seeds", type=int, help="training seeds (default 3; --quick 2)")
    ap.add_argument("--steps", type=int, help="training steps (default 400; --quick 300)")
    ap.add_argument("--crops", type=int, help="crop budget of every train recipe")
    ap.add_argument("--workers", type=int, help="build workers (default: one per core)")
    ap.add_argument("--json", type=Path, help="write the figures here too")
    ap.add_argument("--plot", type=Path, help="write the R@20-against-parts figure here (PNG)")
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
    for spec in args.test:
        ds, _, split = spec.partition(":")
        if not (Path(ds) / "manifest.json").exists():
            print(f"--test {spec}: {ds} is no scenegen dataset (no manifest.json)", file=sys.stderr)
            return 2
        if split and not Path(split).is_file():
            print(f"--test {spec}: no split file {split}", file=sys.stderr)
            return 2
        tests.append(bench.Recipe(f"user-{Path(ds).resolve().name}", dataset=ds,
                                  split_file=split or None, split="test" if split else None))
    seeds = args.seeds or (2 if args.quick else 3)
    steps = args.steps or (300 if args.quick else 400)
    settings = bench.Settings(seeds=tuple(range(seeds)), steps=steps)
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
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1, default=float))
    print(f"kept for the next run: {args.root} ({_size(args.root) / 1e9:.2f} GB: builds and "
          f"results); remove it with python benchmarks/teach.py --clean --root {args.root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
