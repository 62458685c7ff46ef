"""The output contract: schema, file layout, codecs, manifest, and Parquet I/O.

    schema.py    every column of every table, defined once (docs/SCHEMA.md is printed from it)
    paths.py     where each file of a dataset lives
    images.py    PNG and depth codecs
    manifest.py  OUT/manifest.json and shard completeness
    parquet.py   reading and writing Parquet (the only module that imports pyarrow)
"""
