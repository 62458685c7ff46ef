"""Symmetry-aware labels: 10,000 crops x 168 views under a continuous group.

    .venv/bin/python benchmarks/catalog/bench_labels.py [--json FILE]

Compares the closed form for a continuous axis (what the pipeline uses) with brute force over
the group sampled every 1 degree (360 elements per coset), in one run.

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    args = parser(__doc__).parse_args(argv)
    import numpy as np

    from scenegen.posemath import labels, rotations, symmetry, views

    rng = np.random.default_rng(0)
    q = rotations.matrix_to_quat(rotations.random_rotations(rng, 10_000))
    v = views.view_quats(168)
    out = {}
    for orders in [(1, 1, symmetry.INF), (2, 2, 6), (4, 4, 4)]:
        g = symmetry.group(orders)
        key = "_".join("inf" if o == symmetry.INF else str(o) for o in orders)
        labels.sym_d_rot(q[:10], v, g)
        with timer() as t:
            exact = labels.sym_d_rot(q, v, g)
        out[f"{key}_exact_ms"] = round(t() * 1000, 1)
        line = f"orders {orders}: exact {t() * 1000:.0f} ms"
        if g.axis is not None:
            sampled = np.empty_like(exact)
            with timer() as ts:
                for i in range(0, len(q), 500):  # chunks keep the 10k x 168 x 360 product small
                    sampled[i:i + 500] = labels.sym_d_rot_sampled(q[i:i + 500], v, g, 1.0)
            err = float(np.degrees(sampled - exact).max())
            out[f"{key}_sampled_ms"] = round(ts() * 1000, 1)
            out[f"{key}_max_difference_deg"] = round(err, 4)
            line += (f"; sampled (360 elements) {ts() * 1000:.0f} ms ({ts() / t():.0f}x), "
                     f"max difference {err:.3f} deg")
        print(line)
    return report(out, args.json)


if __name__ == "__main__":
    main()
