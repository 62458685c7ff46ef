"""The output contract: schema, file layout, codecs, manifest, and Parquet I/O.

    schema.py    every column of every table, defined once (docs/SCHEMA.md is printed from it)
    paths.py     where each file of a dataset lives
    images.py    PNG and depth codecs
    manifest.py  OUT/manifest.json and shard completeness
    assets.py    every catalog file under the digest its writer recorded, checked one way
    parquet.py   reading and writing Parquet (the only module that imports pyarrow)
complete.py  the one rule for what is complete (judge), and conversions under way
built_from.py  what a shard was built from (config, catalog stamp): stale or current
hashing.py   content hashes of files
locks.py     who writes a folder: the writer and shards locks (flock)
ingest_plan.py  what a cluster ingest's chunk plan promised (options, the merge command)
remote.py    a dataset in object storage (s3://, gs://, ...) read through a local mirror
"""
