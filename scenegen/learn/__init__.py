"""What the data teaches: the paper's pose network trained on a scenegen dataset and scored as
the paper scores it, in one home for `examples/train_pose.py` and the recipe benchmark
(`benchmarks/learn/teach.py`).

    scoring.py   R@20, R@40, d_rot,avg of the top 5 % of views, symmetry-aware, and the exact
                 chance level of a test set (numpy only)
    data.py      a dataset's crops, distances to every view and depth views as arrays in
                 memory, downsampled, with the exact or a detector-like mask (numpy only)
    floors.py    the blind floors: the best fixed top-k views from the training labels
                 alone, for every crop and per training part (numpy only)
    novelty.py   held-out parts of new shapes: a scale-free shape descriptor, and the
                 candidates no training part is near (numpy, trimesh)
    network.py   the paper's two-branch network, its losses (the paper's hinge on the
                 softmax, on raw scores, soft-target cross-entropy), its training and
                 evaluation (PyTorch)
    regress.py   the rotation regression learner: a 6D head on the crop tower, its
                 symmetry-aware and naive losses, scored by the symmetry-aware error (PyTorch)
    learners.py  how a network is trained (`Learner`: loss, mask, head, steps, ...), the
                 choices compared and the default (no PyTorch)
    recipes.py   the recipe benchmark's recipes, test sets and tables (benchmarks/learn/teach.py
                 runs them)
    builds.py    a recipe's catalog generated and its dataset built, grown to its budget
    runs.py      every network of a table trained and scored, kept and read back
    report.py    the table, the table a person reads, the findings against the targets

PyTorch is not a scenegen dependency: network.py and regress.py import it, the rest does not.
"""
