"""A build's work as scheduler jobs: what `scenegen submit` and `models ingest --backend` hand
to the backends (pipeline/backends/), above the build itself.

    submit.py  a planned build's shards as Tasks (`scenegen submit`)
    ingest.py  a catalog's chunks as Tasks (`scenegen models ingest --backend`), their status
    chunks.py  the chunk plan and one chunk task (`scenegen models ingest-chunk`)
"""
