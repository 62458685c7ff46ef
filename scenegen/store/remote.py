"""A dataset in object storage: `s3://`, `gs://` and any URL a pyarrow filesystem (or, with
`pip install scenegen[fsspec]`, an fsspec one) opens, read through a local mirror.

The reader (dataset/reader.py) opens a URL as it opens a folder: the manifest is read
fresh, each crop shard's footer and model ids are read in place (ranged reads, nothing
else of it), and a file is fetched whole into the mirror only when first needed (a shard
before its first row is served; the catalog at open; a model's depth views and the view
spheres when asked). Every fetched file is checked against the sha256 the manifest records
before it is used (DamagedFileError naming its URL otherwise), so a mirror never serves
other bytes than were built.

The mirror is the `cache` folder given (kept between runs: a file already there and
verified is not fetched again), or a temporary folder of this process removed at its end.
Several processes may share one: a file is downloaded under a name of its own process and
renamed into place, and its verification is recorded beside it (its stat), so another
process trusts it without hashing it again.

Credentials and endpoints come the standard way: for S3, AWS_ACCESS_KEY_ID,
AWS_SECRET_ACCESS_KEY, AWS_SESSION_TOKEN, AWS_DEFAULT_REGION and AWS_ENDPOINT_URL (a MinIO or
other S3-compatible server), or ~/.aws; for GCS, GOOGLE_APPLICATION_CREDENTIALS. A transient
error (a dropped connection, a timeout, a 5xx) is retried RETRIES times with a growing pause
and then named; an access refused is named at once with what to check.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

from ..errors import DamagedFileError, ScenegenError

RETRIES = 4  # tries of one read before it is named
BACKOFF_S = 0.25  # the first pause; each next one doubles


class RemoteReadError(ScenegenError):
    """An object that could not be read (access refused, or transient errors past the
    retries); the message names it and what to check."""


def is_url(root) -> bool:
    """Whether `root` names object storage (a URL with a scheme other than file://)."""
    text = str(root)
    return "://" in text and not text.startswith("file://")


def _filesystem(url: str):
    """(pyarrow filesystem, path in it) of `url`: pyarrow's own (s3, gs, hdfs, ...), else
    fsspec's wrapped for pyarrow."""
    import pyarrow as pa
    import pyarrow.fs as pafs

    try:
        return pafs.FileSystem.from_uri(url)
    except (pa.ArrowException, OSError, ValueError) as exc:  # ArrowInvalid: a scheme it lacks
        if "nrecognized filesystem" not in str(exc):
            raise RemoteReadError(f"{url}: cannot be opened ({str(exc).strip()[:160]})") from None
    try:
        import fsspec
    except ImportError:
        raise RemoteReadError(f"{url}: pyarrow reads s3:// and gs:// itself; other schemes need "
                              f"fsspec and its filesystem: pip install scenegen[fsspec]") from None
    fs, path = fsspec.core.url_to_fs(url)
    return pafs.PyFileSystem(pafs.FSSpecHandler(fs)), path


# the error types and codes a store answers a refused request with: the AWS SDK's error type
# names (pyarrow's S3 errors say "AWS Error ACCESS_DENIED during GetObject operation"), S3's
# error codes, and gRPC / Google Cloud status names
_REFUSED_NAMES = {"ACCESS_DENIED", "ACCESSDENIED", "INVALID_ACCESS_KEY_ID", "INVALIDACCESSKEYID",
                  "SIGNATURE_DOES_NOT_MATCH", "SIGNATUREDOESNOTMATCH", "UNRECOGNIZED_CLIENT",
                  "INVALID_CLIENT_TOKEN_ID", "EXPIRED_TOKEN", "EXPIREDTOKEN",
                  "PERMISSION_DENIED", "UNAUTHENTICATED", "FORBIDDEN", "UNAUTHORIZED"}


def _refused(exc: Exception) -> bool:
    """Whether a store refused the request (401 / 403), by the error's own status: its type
    (fsspec's PermissionError), its status code attribute, or the status field of the
    message pyarrow builds ("AWS Error NAME during ...", "HTTP status code 403",
    "Status(PERMISSION_DENIED: ...)"), never a number anywhere in its text (a key named
    b403.txt, a size of 4030 bytes)."""
    import re

    if isinstance(exc, PermissionError):
        return True
    for attr in ("status", "status_code", "code"):
        code = getattr(exc, attr, None)
        if isinstance(code, int) and 100 <= code < 600:
            return code in (401, 403)
    text = str(exc)
    m = re.search(r"AWS Error \[?([A-Za-z_]+)\]? during", text)
    if m:
        return m.group(1).upper() in _REFUSED_NAMES
    m = re.search(r"HTTP (?:status|response) code:? (\d{3})\b", text, re.IGNORECASE)
    if m:
        return int(m.group(1)) in (401, 403)
    m = re.search(r"Status\(([A-Z_]+)\b", text)
    return bool(m) and m.group(1) in _REFUSED_NAMES


class Remote:
    """A dataset at `url`, mirrored file by file into `cache` (or a temporary folder)."""

    def __init__(self, url: str, cache: str | Path | None = None):
        self.url = str(url).rstrip("/")
        self.fs, self.base = _filesystem(self.url)
        if cache is None:
            import atexit
            import shutil
            import tempfile

            cache = tempfile.mkdtemp(prefix="scenegen-mirror-")
            atexit.register(shutil.rmtree, cache, ignore_errors=True)
        self.root = Path(cache) / hashlib.sha256(self.url.encode()).hexdigest()[:16]

    def __getstate__(self) -> dict:  # pyarrow filesystems pickle; a DataLoader's workers share the mirror
        return {"url": self.url, "root": str(self.root)}

    def __setstate__(self, state: dict) -> None:
        self.url, self.root = state["url"], Path(state["root"])
        self.fs, self.base = _filesystem(self.url)

    def name(self, rel: str) -> str:
        """The URL of `rel`."""
        return f"{self.url}/{rel}"

    def _retried(self, rel: str, op):
        """op() with transient errors retried RETRIES times; a missing object is
        FileNotFoundError, a refused one RemoteReadError at once."""
        pause = BACKOFF_S
        for attempt in range(1, RETRIES + 1):
            try:
                return op()
            except FileNotFoundError:
                raise
            except OSError as exc:
                if _refused(exc):
                    raise RemoteReadError(
                        f"{self.name(rel)}: access refused ({str(exc).strip()[:120]}); check "
                        f"the credentials (AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY, "
                        f"GOOGLE_APPLICATION_CREDENTIALS) and the endpoint (AWS_ENDPOINT_URL)"
                    ) from None
                if "NOT FOUND" in str(exc).upper() or "NO SUCH" in str(exc).upper():
                    raise FileNotFoundError(self.name(rel)) from None
                if attempt == RETRIES:
                    raise RemoteReadError(f"{self.name(rel)}: could not be read after {RETRIES} "
                                          f"tries ({str(exc).strip()[:160]})") from None
                time.sleep(pause)
                pause *= 2

    def read_bytes(self, rel: str) -> bytes:
        def op():
            with self.fs.open_input_stream(f"{self.base}/{rel}") as f:
                return f.read()
        return self._retried(rel, op)

    def exists(self, rel: str) -> bool:
        import pyarrow.fs as pafs

        info = self._retried(rel, lambda: self.fs.get_file_info(f"{self.base}/{rel}"))
        return info.type != pafs.FileType.NotFound

    def open_input_file(self, rel: str):
        """A random-access file of `rel` (a shard's footer and columns read in place)."""
        return self._retried(rel, lambda: self.fs.open_input_file(f"{self.base}/{rel}"))

    def fetch(self, rel: str, want: dict | None) -> Path:
        """`rel`'s copy in the mirror, downloaded once and checked against `want` ({"bytes",
        "sha256"}, the manifest's record; None: not checked, e.g. the manifest itself).
        DamagedFileError naming the URL when the object is missing or other bytes."""
        local = self.root / rel
        if want is not None and self._verified(local, want):
            return local
        try:
            data = self.read_bytes(rel)
        except FileNotFoundError:
            raise DamagedFileError(f"{self.name(rel)}: missing (deleted, or never uploaded); "
                                   f"upload the dataset's every file (or re-run its build)") from None
        if want is not None:
            if len(data) != want.get("bytes") or \
                    hashlib.sha256(data).hexdigest() != want.get("sha256"):
                raise DamagedFileError(
                    f"{self.name(rel)}: its bytes are not those the manifest records ({len(data)} "
                    f"bytes, {want.get('bytes')} recorded; damaged in the store or replaced "
                    f"since the build): upload it again from the built dataset")
        local.parent.mkdir(parents=True, exist_ok=True)
        tmp = local.with_name(f".{local.name}.part{os.getpid()}")
        tmp.write_bytes(data)
        os.replace(tmp, local)
        if want is not None:
            self._record(local, want)
        return local

    def forget(self, rel: str) -> None:
        """`rel`'s copy and its verification removed from the mirror (fetched again next)."""
        local = self.root / rel
        for p in (local, self._ok_path(local)):
            p.unlink(missing_ok=True)

    @staticmethod
    def _ok_path(local: Path) -> Path:
        return local.with_name(f".{local.name}.verified")

    def _verified(self, local: Path, want: dict) -> bool:
        """Whether the mirror's copy was verified against `want` and is unchanged since."""
        try:
            st = local.stat()
            rec = json.loads(self._ok_path(local).read_text())
        except (OSError, ValueError):
            return False
        return rec == [want.get("sha256"), st.st_size, st.st_mtime_ns, st.st_ino]

    def _record(self, local: Path, want: dict) -> None:
        st = local.stat()
        ok = self._ok_path(local)
        tmp = ok.with_name(f"{ok.name}.{os.getpid()}")
        tmp.write_text(json.dumps([want.get("sha256"), st.st_size, st.st_mtime_ns, st.st_ino]))
        os.replace(tmp, ok)
