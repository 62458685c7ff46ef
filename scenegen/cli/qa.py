"""`scenegen qa` and `scenegen materials preview`: what a dataset and the materials look like."""

from __future__ import annotations

from pathlib import Path

from ..errors import EXIT_OK, EXIT_PARTIAL, UsageError
from .args import (
    check_writable,
)
from .parser import command


def _qa(args) -> int:
    from ..qa.report import run_qa
    from ..store import paths

    if not (args.out / paths.MANIFEST).exists():
        raise UsageError(f"{args.out}: no manifest.json; is this a scenegen build output?")
    if args.sample < 1:
        raise UsageError(f"--sample {args.sample}: the rows to check are at least 1")
    report_dir = args.report_dir or args.out / "qa"
    check_writable(report_dir, f"write the report elsewhere: scenegen qa {args.out} --out DIR")
    path, doc, ok = run_qa(args.out, sample_size=args.sample, seed=args.seed,
                           report_dir=report_dir)
    for c in doc["checks"]:
        print(f"  {'pass' if c['passed'] else 'FAIL'}  {c['name']}: {c['detail']}")
    if doc["missing"]:
        print(f"  partial: {doc['missing']}")
    print(f"QA report: {path} ({doc['seconds']} s); figures and checks: {path.parent / 'qa.json'}")
    return EXIT_OK if ok else EXIT_PARTIAL


def _preview(args) -> int:
    from ..render.preview import preview_sheet

    check_writable(args.out.parent, "give a writable --out")
    path = preview_sheet(args.out, size=args.size, spp=args.spp)
    print(f"material sheet: {path}")
    return EXIT_OK


def add(sub, parents: dict) -> None:
    """qa, materials preview."""
    logp = (parents["log"],)
    q = command(sub, "qa", "dataset QA report: OUT/qa/report.html and qa.json", _qa, "qa", logp)
    q.add_argument("out", type=Path, help="a dataset folder (scenegen build --out)")
    q.add_argument("--sample", type=int, default=300,
                   help="rows decoded and reprojected for the expensive checks (default 300)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", type=Path, dest="report_dir",
                   help="folder for report.html and qa.json (default OUT/qa)")
    mat = sub.add_parser("materials", help="material library")
    matsub = mat.add_subparsers(dest="materials_cmd", required=True)
    prev = command(matsub, "preview", "render a swatch sheet of every material", _preview,
                   "build", logp)
    prev.add_argument("--out", type=Path, default=Path("materials_sheet.png"))
    prev.add_argument("--size", type=int, default=96, help="swatch size in pixels")
    prev.add_argument("--spp", type=int, default=8, help="Cycles samples per pixel")
