"""Symmetry-aware labels: 10,000 crops x 168 views under a continuous group.

    .venv/bin/python benchmarks/bench_labels.py

Compares the closed form for a continuous axis (what the pipeline uses) with brute force over
the group sampled every 1 degree (360 elements per coset), in one run.
"""

import time

import numpy as np

from scenegen.posemath import labels, rotations, symmetry, views

rng = np.random.default_rng(0)
q = rotations.matrix_to_quat(rotations.random_rotations(rng, 10_000))
v = views.view_quats(168)
for orders in [(1, 1, symmetry.INF), (2, 2, 6), (4, 4, 4)]:
    g = symmetry.group(orders)
    labels.sym_d_rot(q[:10], v, g)
    t = time.perf_counter()
    exact = labels.sym_d_rot(q, v, g)
    t_exact = time.perf_counter() - t
    line = f"orders {orders}: exact {t_exact * 1000:.0f} ms"
    if g.axis is not None:
        t = time.perf_counter()
        out = np.empty_like(exact)
        for i in range(0, len(q), 500):  # chunks keep the 10k x 168 x 360 product in memory
            out[i:i + 500] = labels.sym_d_rot_sampled(q[i:i + 500], v, g, 1.0)
        t_s = time.perf_counter() - t
        err = np.degrees(out - exact).max()
        line += f"; sampled (360 elements) {t_s * 1000:.0f} ms ({t_s / t_exact:.0f}x), " \
                f"max difference {err:.3f} deg"
    print(line)
