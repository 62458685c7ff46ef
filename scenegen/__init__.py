"""scenegen: synthetic training data for pose estimation of symmetric industrial objects.

The stages, one package each, data flowing one way as plain values:

    catalog/   CAD files -> normalised models, collision shapes, symmetry   (trimesh, OpenCASCADE)
    scene/     (seed, index) -> scene spec -> settled on the table            (pybullet in physics)
    render/    settled spec -> RGB, depth and instance frames                 (bpy)
    crops/     frames -> crop rows with poses and labels; depth views
    store/     schema, file layout, codecs, manifest, Parquet                 (pyarrow in parquet)
    pipeline/  plan, one shard, the local process pool
    posemath/  rotations, view spheres, symmetry groups, labels              (numpy, scipy)
    dataset.py the trainer's reader
"""

__version__ = "0.1.0"
