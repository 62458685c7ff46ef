"""scenegen: synthetic training data for pose estimation of symmetric industrial objects.

The stages, one package each, data flowing one way as plain values:

    catalog/    CAD files -> normalised models, collision shapes, symmetry  (trimesh, OpenCASCADE)
    scene/      (seed, index) -> scene spec -> settled on the table
    crops/      frames -> crop rows with poses and labels; depth views
    render/     settled spec -> frames and crops: the renderer and one strategy per render.region (bpy)
    store/      schema, file layout, codecs, manifest, Parquet               (pyarrow in parquet)
    pipeline/   plan, one shard, the local process pool, schedulers
    posemath/   rotations, view spheres, symmetry groups, labels             (numpy, scipy)
    appearance/ the material library as data, below the sampler and the renderer
    bullet.py   the PyBullet client, below catalog/ (V-HACD) and scene/ (settling)
    environment.py  the versions and CPU kernels that make the bytes, recorded with the data
    dataset/    the trainer's reader
    learn/      the paper's pose network trained and scored on a dataset (PyTorch, optional)
    qa/         the dataset QA report
    export/     a built dataset in other tools' formats (BOP, Hugging Face), one skeleton
    config/     the typed config (the recipe's values, presets, the hash), RunOptions
    cli/        the command line, one module per command family; __main__.py runs it
    errors.py   the error tree and exit codes; logs.py logging; stopping.py SIGTERM / SIGINT
    workers.py  supervised worker processes (a crash or hang fails one job, not the run)
    extras.py   which extra a command needs (the build, qa ones); resources/ packaged data

`LAYERS` is the import order, lowest floor first: a module imports only from its own package
and from packages on lower floors (tests/test_layout.py checks every import, lazy ones too).
crops/ sits below render/ because it takes frames as plain arrays, while a render strategy
(render/strategy.py) drives the renderer and the cropper together.
"""

__version__ = "0.1.0"

LAYERS = (
    ("errors",),
    ("config", "environment", "extras", "logs", "stopping", "store", "posemath", "resources"),
    ("workers", "bullet", "appearance"),
    ("catalog",),
    ("scene",),
    ("crops",),
    ("render",),
    ("dataset",),
    ("qa", "export", "learn"),
    ("pipeline",),
    ("cli",),
    ("__main__",),
)
