"""What a config's hash covers: the fields that do not change the data, the hash's version
and the versions that changed the data of some configs (Config.hash, data_since)."""

from __future__ import annotations

# Fields that do not change the data, by section: how many scenes, how long a shard or a
# file reader may take and how much memory a reader may use (a file past them is rejected,
# never read differently), and the threads Cycles renders on (pixels are identical).
_NOT_HASHED = {"dataset": ("scenes", "shard_timeout_s"),
               "catalog": ("reader_timeout_s", "reader_memory_mb"),
               "render": ("threads",)}
# bumped when what the hash covers changes, or when the code makes other data from some
# configs; hashes of another version are compared by config (Config.data_since).
HASH_VERSION = 5
# version: (the look factors it changed the data of when varied, None: every config; why)
DATA_CHANGES: dict[int, tuple[tuple[str, ...] | None, str]] = {
    3: (None, "its physics settle scenes into other poses (PyBullet's "
              "deterministicOverlappingPairs, scenegen/bullet.py)"),
    4: (("sensor", "surfaces", "finishes"),
        "its varied camera, surfaces and finishes render other pixels (the camera on whole "
        "frames with auto-exposure, wear on surfaces, grime on parts)"),
    5: (None, "its whole (amodal) silhouettes are sampled at pixel centres, exactly as the "
              "instance pass (they were about 1.5 % too large): px_count_all, visib_fract, "
              "bbox_obj, BOP's mask/ and which objects pass crops.min_visib_fract change"),
}
