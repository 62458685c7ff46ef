#!/bin/bash
set -e
# the four builds of benchmarks/learner_experiments.py, into $SCENEGEN_EXP_ROOT (/tmp/exp)
HERE=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "${SCENEGEN_EXP_ROOT:-/tmp/exp}" && cd "${SCENEGEN_EXP_ROOT:-/tmp/exp}"
S=$HERE/.venv/bin/scenegen
PY=$HERE/.venv/bin/python
read CORE TRAINED HELD < <($PY -c "
import sys; sys.path.insert(0,'$HERE')
from scenegen.learn.bench import _families
c,t,h=_families(); print(','.join(c), ','.join(t), ','.join(h))")
COMMON="--preset learn --set crops.size=64 --set labels.depth_view_size=32 --set cameras.n_oblique=3 --set cameras.n_overhead=1 --set catalog.estimate_symmetry=false --set catalog.convex_ratio=0.01 --workers 2 --shard-size 10"
t0=$(date +%s)
[ -d gen_train ] || $S models generate --count 300 --seed 1 --families $TRAINED --out gen_train >/dev/null 2>&1
[ -d gen_held ] || $S models generate --count 60 --seed 902 --families $TRAINED --out gen_held >/dev/null 2>&1
[ -d gen_unseen ] || $S models generate --count 60 --seed 901 --families $HELD --out gen_unseen >/dev/null 2>&1
echo "generated $(( $(date +%s) - t0 )) s"
$S build --models gen_train --labels gen_train/symmetry_labels.json --out train --scenes 300 --seed 0 $COMMON > train.log 2>&1 || true
echo "train $(( $(date +%s) - t0 )) s"
mkdir -p set1 && cp -r train/cache train/models train/collision train/obj_ids.json set1/ 2>/dev/null || true
$S build --models gen_train --labels gen_train/symmetry_labels.json --out set1 --scenes 60 --seed 101 $COMMON > set1.log 2>&1 || true
echo "set1 $(( $(date +%s) - t0 )) s"
$S build --models gen_held --labels gen_held/symmetry_labels.json --out set2 --scenes 60 --seed 902 $COMMON > set2.log 2>&1 || true
echo "set2 $(( $(date +%s) - t0 )) s"
$S build --models gen_unseen --labels gen_unseen/symmetry_labels.json --out set3 --scenes 60 --seed 901 $COMMON > set3.log 2>&1 || true
echo "set3 $(( $(date +%s) - t0 )) s"
