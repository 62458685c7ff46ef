#!/bin/sh
# Three fixed-seed builds (render.region frame with output.frames, crops, crop_cameras) of three
# demo parts, for checking that a change leaves the output alone:
#   sh benchmarks/render/fixed_seed_builds.sh /tmp/before   (on the old commit)
#   sh benchmarks/render/fixed_seed_builds.sh /tmp/after    (on the new one)
#   python benchmarks/render/compare_builds.py /tmp/before_crops /tmp/after_crops   (and _frame, _cc)
# SCENEGEN: the command to run (default: scenegen; for a worktree of an old commit,
# "env PYTHONPATH=/path/to/worktree python -m scenegen"). The builds run in a scratch folder:
# `python -m` puts the current folder first on sys.path, and a checkout's scenegen/ there
# would shadow the worktree's. EXTRA: more options for every build (e.g. "--set scene.look=varied").
set -e
P=$(realpath -m "$1")
S=${SCENEGEN:-scenegen}
HERE=$(cd "$(dirname "$0")/../.." && pwd)
W=$(mktemp -d)
for n in hex_nut plain_washer l_bracket; do cp "$HERE/scenegen/catalog/demo_models/$n.ply" "$W/"; done
python3 -c "
import json, sys; d = json.load(open('$HERE/manifests/demo_symmetry_labels.json'))
json.dump({'models': {n: d['models'][n] for n in ['hex_nut.ply', 'plain_washer.ply', 'l_bracket.ply']}},
          open('$W/labels.json', 'w'))"
cd "$W"
common="--models $W --labels $W/labels.json --scenes 4 --shard-size 2 --preset preview
 --set render.width=96 --set render.height=72 --set cameras.n_oblique=2 --set cameras.n_overhead=1
 --set crops.size=64 --set labels.depth_view_size=32 --workers 2 --force ${EXTRA:-}"
$S build $common --out "${P}_frame" --set render.region=frame --set output.frames=true
$S build $common --out "${P}_crops" --set render.region=crops
$S build $common --out "${P}_cc" --set render.region=crop_cameras
rm -rf "$W"
