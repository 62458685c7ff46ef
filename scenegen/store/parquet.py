"""Parquet in and out: the one module that imports pyarrow.

Files are written to a temporary name beside the target and renamed into place, so a
reader never sees a half-written file.
"""

from __future__ import annotations

import errno
import functools
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import DamagedFileError
from . import paths
from .schema import SCHEMA_VERSION

# what pyarrow raises for a file that is not the Parquet it was (a damaged page or footer)
READ_ERRORS = (OSError, pa.ArrowException, UnicodeDecodeError)

FIX = ("it changed after it was written; `scenegen status` lists it as corrupt and re-running "
       "the build (or `scenegen run-shard OUT --index I`) rebuilds it")


def _damaged(path: Path, exc: Exception) -> DamagedFileError:
    """Which row group of `path` fails to read (each page's checksum is verified)."""
    first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else type(exc).__name__
    try:
        f = pq.ParquetFile(path, page_checksum_verification=True)
    except READ_ERRORS as footer:
        return DamagedFileError(f"{path}: not a readable Parquet file ({str(footer)[:120]}); {FIX}")
    start = 0
    for g in range(f.num_row_groups):
        n = f.metadata.row_group(g).num_rows
        try:
            f.read_row_group(g)
        except READ_ERRORS as bad:
            return DamagedFileError(f"{path}: row group {g} (rows {start}..{start + n - 1}) is "
                                    f"damaged ({str(bad).strip()[:120]}); {FIX}")
        start += n
    return DamagedFileError(f"{path}: {first}; {FIX}")


def _verified(read):
    """Every read checks each page's CRC; a damaged file raises DamagedFileError naming the
    file and the row group, never returns wrong values."""
    @functools.wraps(read)
    def wrapper(path, *args, **kwargs):
        try:
            return read(path, *args, **kwargs)
        except (FileNotFoundError, PermissionError, IsADirectoryError):
            raise
        except READ_ERRORS as exc:
            raise _damaged(Path(path), exc) from None
    return wrapper


def _file(path: str | Path) -> pq.ParquetFile:
    return pq.ParquetFile(path, page_checksum_verification=True)


def _table(path: str | Path, columns: list[str] | None = None) -> pa.Table:
    return pq.read_table(path, columns=columns, page_checksum_verification=True)


def write(path: str | Path, rows: list[dict[str, Any]], schema: pa.Schema | None = None,
          metadata: dict[str, Any] | None = None, row_group_size: int | None = None,
          other_metadata: dict[str, str] | None = None) -> int:
    """Write rows (a list of dicts) atomically; returns the file size in bytes. `metadata`
    is written under scenegen.* keys, `other_metadata` under its own keys (other tools')."""
    path = Path(path)
    if schema is not None:
        _check_rows(path, rows, schema.names)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(rows, schema=schema) if rows or schema is not None else pa.table({})
    meta = {b"scenegen.schema_version": SCHEMA_VERSION.encode()}
    for key, value in (metadata or {}).items():
        meta[f"scenegen.{key}".encode()] = (value if isinstance(value, str)
                                             else json.dumps(value, sort_keys=True)).encode()
    meta.update({k.encode(): v.encode() for k, v in (other_metadata or {}).items()})
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
    tmp = paths.temp_beside(path, os.getpid())
    try:  # page checksums: a damaged page is an error when read, never wrong values
        pq.write_table(table, tmp, compression="zstd", row_group_size=row_group_size,
                       write_page_checksum=True)
        os.replace(tmp, path)
    except OSError as exc:  # Arrow's own errors carry no file name, often no errno
        tmp.unlink(missing_ok=True)
        code = exc.errno or next((e for e, words in _DISK_WORDS.items() if words in str(exc)), None)
        if code is None:
            raise
        raise OSError(code, os.strerror(code), str(path)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path.stat().st_size


_DISK_WORDS = {errno.ENOSPC: "No space left", errno.EDQUOT: "quota exceeded",
               errno.EROFS: "Read-only file system", errno.EACCES: "Permission denied"}


def _check_rows(path: Path, rows: list[dict], names: list[str]) -> None:
    """Every row has exactly the schema's columns: Arrow would write a forgotten one as null
    and drop an extra one, without a word."""
    want = set(names)
    for i, row in enumerate(rows):
        if row.keys() != want:
            missing, extra = sorted(want - row.keys()), sorted(row.keys() - want)
            raise ValueError(f"{path.name}: row {i} does not match the schema (missing "
                             f"{missing}, not in the schema {extra}); see store/schema.py")


@_verified
def read(path: str | Path, columns: list[str] | None = None) -> list[dict[str, Any]]:
    return _table(path, columns).to_pylist()


def read_where(path: str | Path, column: str, values) -> list[dict[str, Any]]:
    """The rows whose `column` is one of `values`, in file order: every page read and
    checked, only those rows made Python objects (a shard's models of a 100,000-row
    catalog)."""
    import pyarrow.compute as pc

    t = _table(path)
    return t.filter(pc.is_in(t[column], value_set=pa.array(sorted(values), t[column].type))
                    ).to_pylist()


def footer_of(source, name: str) -> dict[str, Any]:
    """`file_info` of an open random-access file (a remote object read in place); `name`
    what errors call it."""
    try:
        f = pq.ParquetFile(source, page_checksum_verification=True)
        return {"columns": f.schema_arrow.names, "rows": f.metadata.num_rows,
                "metadata": scenegen_metadata(f.schema_arrow)}
    except (OSError, pa.ArrowException) as exc:
        raise DamagedFileError(f"{name}: not a readable Parquet file "
                               f"({str(exc).strip()[:120]}); {FIX}") from None


def column_of(source, name: str, column: str) -> list:
    """One column of an open random-access file, only its pages read."""
    try:
        return pq.read_table(source, columns=[column], page_checksum_verification=True
                             ).column(0).to_pylist()
    except (OSError, pa.ArrowException) as exc:
        raise DamagedFileError(f"{name}: column {column} unreadable "
                               f"({str(exc).strip()[:120]}); {FIX}") from None


def table_from_bytes(path: str | Path, data: bytes, columns: list[str] | None = None) -> pa.Table:
    """A file's table parsed from `data`, its bytes already read (and checked) by the
    caller; every page's checksum verified, a damaged one DamagedFileError naming `path`."""
    try:
        return pq.read_table(pa.BufferReader(data), columns=columns,
                             page_checksum_verification=True)
    except (OSError, pa.ArrowException, UnicodeDecodeError) as exc:
        raise DamagedFileError(f"{path}: not a readable Parquet file "
                               f"({str(exc).strip()[:120]}); {FIX}") from None


@_verified
def read_table(path: str | Path, columns: list[str] | None = None) -> pa.Table:
    return _table(path, columns)


@_verified
def read_rows(path: str | Path, rows: list[int], columns: list[str] | None = None
              ) -> list[dict[str, Any]]:
    """Rows by index, reading only the row groups that hold them (random access to big
    shards without reading whole files)."""
    import bisect

    f = _file(path)
    starts, total = [], 0
    for g in range(f.num_row_groups):
        starts.append(total)
        total += f.metadata.row_group(g).num_rows
    by_group: dict[int, list[int]] = {}
    for r in rows:
        by_group.setdefault(bisect.bisect_right(starts, r) - 1, []).append(r)
    out: dict[int, dict] = {}
    for g, rs in by_group.items():
        t = f.read_row_group(g, columns=columns).to_pylist()
        for r in rs:
            out[r] = t[r - starts[g]]
    return [out[r] for r in rows]


@_verified
def rows_where(path: str | Path, equal: dict[str, Any], columns: list[str]) -> list[dict]:
    """Rows of one file whose columns equal the given values (a pushed-down filter)."""
    import pyarrow.compute as pc

    t = _table(path, sorted(set(columns) | set(equal)))
    mask = None
    for k, v in equal.items():
        m = pc.equal(t.column(k), v)
        mask = m if mask is None else pc.and_(mask, m)
    return t.filter(mask).select(columns).to_pylist() if mask is not None else []


def _arrow_type(t: str) -> pa.DataType:
    t = t.strip()
    if t.startswith("list<"):
        inner = t[5:t.rindex(">")]
        return pa.list_(_arrow_type(inner))
    if t == "image":  # the Hugging Face `datasets` Image feature's storage
        return pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    return {"string": pa.string(), "binary": pa.binary(), "int32": pa.int32(),
            "int64": pa.int64(), "float32": pa.float32(), "float64": pa.float64(),
            "bool": pa.bool_()}[t]


def schema(columns: list[tuple[str, str, str]]) -> pa.Schema:
    """Arrow schema from a (name, type, description) column list (see schema.py)."""
    return pa.schema([pa.field(n, _arrow_type(t)) for n, t, _ in columns])


@_verified
def columns(path: str | Path) -> dict[str, Any]:
    """A whole file as columns for fast row access: list columns of equal length become 2-D
    numpy arrays, numeric columns numpy arrays, binaries whose values all have one length
    (fixed-size encoded arrays) a 2-D uint8 array over Arrow's buffer (no copy), other
    strings and binaries Python lists."""

    table = _table(path)
    out: dict[str, Any] = {}
    n = table.num_rows
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        if pa.types.is_struct(col.type) and col.type.get_field_index("bytes") >= 0:
            col = col.field("bytes")  # an Image cell (output.images = png): its bytes
        t = col.type
        if pa.types.is_binary(t) and n and col.null_count == 0:
            offsets = np.frombuffer(col.buffers()[1], np.int32)[col.offset:col.offset + n + 1]
            lengths = np.diff(offsets)
            if lengths[0] > 0 and (lengths == lengths[0]).all():
                data = np.frombuffer(col.buffers()[2], np.uint8)
                out[name] = data[offsets[0]:offsets[-1]].reshape(n, int(lengths[0]))
                continue
        if pa.types.is_list(t) and pa.types.is_primitive(t.value_type) and n:
            lengths = col.value_lengths().to_numpy(zero_copy_only=False)
            if (lengths == lengths[0]).all():
                out[name] = col.flatten().to_numpy(zero_copy_only=False).reshape(n, -1)
                continue
        if pa.types.is_integer(t) or pa.types.is_floating(t):
            out[name] = col.to_numpy(zero_copy_only=False)
        else:
            out[name] = col.to_pylist()
    return out


@_verified
def file_info(path: str | Path) -> dict[str, Any]:
    """Columns, row count and scenegen metadata (decoded) from the footer alone."""
    f = _file(path)
    return {"columns": f.schema_arrow.names, "rows": f.metadata.num_rows,
            "metadata": scenegen_metadata(f.schema_arrow)}


def scenegen_metadata(schema: pa.Schema) -> dict[str, Any]:
    """The scenegen.* keys of a file's (or table's) schema metadata, decoded as written."""
    meta = {}
    for k, v in (schema.metadata or {}).items():
        if k.startswith(b"scenegen."):
            key, text = k.decode().removeprefix("scenegen."), v.decode()
            if key in ("config_hash", "schema_version"):  # written as plain strings
                meta[key] = text
                continue
            try:
                meta[key] = json.loads(text)
            except ValueError:
                meta[key] = text
    return meta
