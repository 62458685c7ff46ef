"""`scenegen export bop / hf / webdataset / bop-eval` and `scenegen convert`: a built
dataset in other tools' formats."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import EXIT_OK
from .args import (
    check_writable,
)
from .parser import command, wait_flag


def _export_bop(args) -> int:
    from ..export.bop import export_bop
    from ..export.bop.params import registration_lines
    from ..pipeline.plan import read_plan

    check_writable(args.dest.parent, "give a DEST in a folder you can write")
    counts = export_bop(args.dataset, args.dest, rgb_format=args.rgb, force=args.force,
                        complete_only=args.complete_only, wait=args.wait)
    removed = f", {counts['removed']} removed (no longer in the dataset)" if counts["removed"] else ""
    for line in counts.get("left_out", [])[:20]:
        print(f"  left out (--complete-only): {line}", file=sys.stderr)
    print(f"BOP dataset: {args.dest} ({counts['scenes']} scenes written, {counts['skipped']} "
          f"already there{removed}; {counts['images']} images, {counts['gt']} object instances; "
          f"{counts['targets']} test targets)")
    print(f"to register it with the BOP toolkit, add these two lines at the end of "
          f"bop_toolkit_lib/dataset_params.py (dataset name {args.dest.resolve().name!r}, "
          f"split train, split type pbr; {counts['params'].name} says more):")
    for line in registration_lines(args.dest):
        print("    " + line)
    policy = read_plan(args.dataset)["config"]["catalog"]["scale_policy"]
    if policy != "none":
        print(f"note: catalog.scale_policy = {policy}: the models were scaled (fit: to a 20 cm "
              f"diagonal), so sizes and translations are not the CAD's own; build with "
              f"--set catalog.scale_policy=none for metric size")
    return EXIT_OK


def _export_hf(args) -> int:
    from ..export.hf import export_hf, read_citation

    citation = read_citation(args.citation) if args.citation else None
    check_writable(args.dest.parent, "give a DEST in a folder you can write")
    rep = export_hf(args.dataset, args.dest, split_file=args.split_file,
                    split_seed=args.split_seed, license=args.license, citation=citation,
                    force=args.force, wait=args.wait, complete_only=args.complete_only)
    for line in rep.left_out[:20]:
        print(f"  left out (--complete-only): {line}", file=sys.stderr)
    counts = ", ".join(f"{s} {n} crops of {rep.models[s]} models" for s, n in rep.rows.items())
    print(f"Hugging Face dataset: {args.dest} ({counts}; {rep.files} files, "
          f"{rep.bytes / 1e6:.1f} MB); load it with datasets.load_dataset({str(args.dest)!r}), "
          f"or upload it: huggingface-cli upload NAME {args.dest} --repo-type dataset")
    return EXIT_OK


def _export_webdataset(args) -> int:
    from ..export.webdataset import export_webdataset

    check_writable(args.dest.parent, "give a DEST in a folder you can write")
    counts = export_webdataset(args.dataset, args.dest, rgb_format=args.rgb,
                               shuffle=args.shuffle, per_shard=args.per_shard,
                               force=args.force, complete_only=args.complete_only,
                               wait=args.wait)
    for line in counts.get("left_out", [])[:20]:
        print(f"  left out (--complete-only): {line}", file=sys.stderr)
    order = "key order" if args.shuffle is None else f"shuffled by seed {args.shuffle}"
    print(f"BOP-webdataset: {args.dest} ({counts['shards']} shards of at most "
          f"{args.per_shard} images, {order}; {counts['images']} images, {counts['gt']} object "
          f"instances); read one with bop_toolkit_lib.dataset.bop_webdataset.load_image_data, "
          f"or stream them: webdataset.WebDataset({str(args.dest)!r} + "
          f"'/shard-{{000000..{counts['shards'] - 1:06d}}}.tar')")
    return EXIT_OK


def _export_bop_eval(args) -> int:
    from ..export.bop.toolkit import eval as bop_eval

    scores = bop_eval.evaluate(args.dest, args.results, args.python, eval_dir=args.eval_dir,
                               errors=tuple(e.strip() for e in args.errors.split(",") if e),
                               workers=args.workers, renderer=args.renderer)
    bop_eval.main_print(scores)
    return 0


def _convert(args) -> int:
    from ..pipeline.convert import convert
    from ..pipeline.plan import read_plan

    read_plan(args.out)  # a folder that is no planned build: one line, nothing created
    check_writable(args.out, "convert rewrites the dataset in place: run it where it is writable")
    rep = convert(args.out, args.images, progress=True, wait=args.wait)
    if not rep.shards and not rep.views:
        print(f"{args.out}: already output.images = {args.images} ({rep.shards_before} shards); "
              f"nothing to do")
        return EXIT_OK
    ratio = f" ({rep.bytes_after / rep.bytes_before:.2f}x)" if rep.bytes_before else ""
    print(f"{args.out}: output.images = {args.images}: {rep.shards} shards and {rep.views} depth "
          f"views files converted ({rep.shards_before} already converted), "
          f"{rep.bytes_before / 1e6:.1f} MB -> {rep.bytes_after / 1e6:.1f} MB{ratio}, "
          f"{rep.seconds:.1f} s; every image read back equal")
    return EXIT_OK


def add(sub, parents: dict) -> None:
    """export bop / hf / bop-eval, convert."""
    logp = (parents["log"],)
    ex = sub.add_parser("export", help="a built dataset in another format")
    exsub = ex.add_subparsers(dest="export_cmd", required=True)
    _add_bop(exsub, logp)
    _add_hf(exsub, logp)
    _add_webdataset(exsub, logp)
    _add_bop_eval(exsub, logp)
    cv = command(sub, "convert", "rewrite a built dataset's images (crops, frames, depth "
                 "views) as PNG in the Hugging Face Image layout, or back to SGA1, without "
                 "rendering: verified, atomic, resumable", _convert, "build", logp)
    cv.add_argument("out", type=Path, help="a built dataset folder (every shard complete)")
    cv.add_argument("--images", choices=["png", "sga1"], required=True,
                    help="png: what `datasets` and any Parquet viewer show as images; sga1: "
                         "the default, fastest to read")
    wait_flag(cv)


def _complete_only_flag(p) -> None:
    p.add_argument("--complete-only", action="store_true",
                   help="export the shards that are complete and leave out the stale, "
                        "corrupt and unfinished ones (the export record lists them)")


def _add_bop(exsub, logp) -> None:
    eb = command(exsub, "bop", "write a BOP dataset (needs a build with output.frames = true)",
                 _export_bop, "build", logp)
    eb.add_argument("dataset", type=Path, help="a dataset folder built with whole frames")
    eb.add_argument("dest", type=Path, help="the BOP dataset folder to write (resumable)")
    eb.add_argument("--rgb", choices=["png", "jpg"], default="jpg",
                    help="rgb/ images as JPEG (quality 95, default: what BOP's train_pbr "
                         "holds and the toolkit reads) or PNG (lossless)")
    eb.add_argument("--force", action="store_true",
                    help="replace a DEST that holds another dataset's export")
    _complete_only_flag(eb)
    wait_flag(eb)


def _add_hf(exsub, logp) -> None:
    eh = command(exsub, "hf", "write a Hugging Face dataset folder: the crops by split "
                 "(by model), PNG images, a dataset card (README.md) that load_dataset reads",
                 _export_hf, "build", logp)
    eh.add_argument("dataset", type=Path, help="a built dataset folder (every shard complete)")
    eh.add_argument("dest", type=Path, help="the folder to write (whole or absent)")
    eh.add_argument("--split-file", type=Path,
                    help='JSON {"train": [...], "val": [...], "test": [...]} of model ids or '
                         "source paths (default: seeded by model id, 80 / 10 / 10 %%)")
    eh.add_argument("--split-seed", type=int, default=0, help="the seeded split's seed (default 0)")
    eh.add_argument("--license", default="other",
                    help="the card's licence id, e.g. cc-by-4.0 (the CAD models' licences decide "
                         "it; default other)")
    eh.add_argument("--citation", type=Path, help="a BibTeX file for the card's citation")
    eh.add_argument("--force", action="store_true",
                    help="replace a DEST that holds an earlier export (of any dataset)")
    _complete_only_flag(eh)
    wait_flag(eh)


def _add_webdataset(exsub, logp) -> None:
    from ..export.webdataset import PER_SHARD

    ew = command(exsub, "webdataset", "write BOP-webdataset tar shards, the format the BOP "
                 "Challenge's unseen-object training sets (MegaPose) come in (needs a build "
                 "with output.frames = true)", _export_webdataset, "build", logp)
    ew.add_argument("dataset", type=Path, help="a dataset folder built with whole frames")
    ew.add_argument("dest", type=Path, help="the folder to write (whole or absent)")
    ew.add_argument("--rgb", choices=["png", "jpg"], default="jpg",
                    help="KEY.rgb.jpg at quality 95 (default: what the toolkit's reader and "
                         "MegaPose's sets use) or KEY.rgb.png (lossless)")
    ew.add_argument("--shuffle", type=int, metavar="SEED",
                    help="put the images into the shards in an order drawn from SEED (default: "
                         "key order), so a reader streaming them sees a mixed sample")
    ew.add_argument("--per-shard", type=int, default=PER_SHARD,
                    help=f"images a tar (default {PER_SHARD}, as the BOP Challenge's shards)")
    ew.add_argument("--force", action="store_true",
                    help="replace a DEST that holds an earlier export (of any dataset)")
    _complete_only_flag(ew)
    wait_flag(ew)


def _add_bop_eval(exsub, logp) -> None:
    ev = command(exsub, "bop-eval", "score BOP results files against a BOP export with the "
                 "BOP toolkit's own scripts (VSD, MSSD, MSPD: eval_bop19_pose.py's scores)",
                 _export_bop_eval, "build", logp)
    ev.add_argument("dest", type=Path, help="a `scenegen export bop` folder")
    ev.add_argument("results", type=Path, nargs="+",
                    help="BOP results files (METHOD_DEST-train[-pbr].csv, as the toolkit names "
                         "them; DEST is the export folder's name)")
    ev.add_argument("--python", required=True,
                    help="a Python with the toolkit installed editable (pip install -e "
                         "bop_toolkit/), at commit cea62d6 or later")
    ev.add_argument("--eval-dir", type=Path,
                    help="where the errors and scores go (default DEST/../bop_eval)")
    ev.add_argument("--errors", default="vsd,mssd,mspd",
                    help="comma-separated, of vsd, mssd, mspd (default all three)")
    ev.add_argument("--workers", type=int, default=1, help="the toolkit's --num_workers")
    ev.add_argument("--renderer", default="vispy",
                    help="the toolkit's VSD renderer: vispy (default), cpp or python")
