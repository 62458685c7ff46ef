"""What the data teaches: the paper's pose network trained on a scenegen dataset and scored as
the paper scores it, in one home for `examples/train_pose.py` and the recipe benchmark
(`benchmarks/teach.py`).

    scoring.py   R@20, R@40, d_rot,avg of the top 5 % of views, symmetry-aware, and the exact
                 chance level of a test set (numpy only)
    data.py      a dataset's crops, distances to every view and depth views as arrays in
                 memory, downsampled (numpy only)
    network.py   the paper's two-branch network, its structured hinge loss with the
                 symmetry-aware or the naive margin, training and evaluation (PyTorch)

PyTorch is not a scenegen dependency: network.py imports it, the rest does not.
"""
