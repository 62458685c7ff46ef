"""What the data teaches: the paper's pose network trained on a scenegen dataset and scored as
the paper scores it, in one home for `examples/train_pose.py` and the recipe benchmark
(`benchmarks/teach.py`).

    scoring.py   R@20, R@40, d_rot,avg of the top 5 % of views, symmetry-aware, and the exact
                 chance level of a test set (numpy only)
    data.py      a dataset's crops, distances to every view and depth views as arrays in
                 memory, downsampled (numpy only)
    network.py   the paper's two-branch network, its losses (the paper's hinge on the
                 softmax, on raw scores, soft-target cross-entropy), the Learner choices,
                 training and evaluation (PyTorch)
    bench.py     the recipe benchmark: recipes built, networks trained, four kinds of test
                 set scored with their chance levels (benchmarks/teach.py runs it)

PyTorch is not a scenegen dependency: network.py imports it, the rest does not.
"""
