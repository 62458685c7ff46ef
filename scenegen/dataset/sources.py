"""Where a dataset's files are read from: a local folder, or object storage through a local
mirror (store/remote.py). The reader asks one of these, so it reads a URL as it reads a
folder, with the same checks.

    name(rel)          the file as messages name it (its path, or its URL)
    path(rel)          where the file is (or will be) on this machine
    footer(rel)        its Parquet footer (columns, rows, scenegen metadata): read in place
    model_ids(rel)     a crop shard's model_id column, read in place
    checked(rel, want) the file on this machine, its bytes checked against `want`
                       ({"bytes", "sha256"}: the manifest's record; DamagedFileError naming
                       it otherwise); a remote file is fetched first
    exists(rel)
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..store import parquet


class Folder:
    """A dataset in a local folder."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def name(self, rel: str) -> str:
        return str(self.root / rel)

    def path(self, rel: str) -> Path:
        return self.root / rel

    def footer(self, rel: str) -> dict:
        return parquet.file_info(self.root / rel)

    def model_ids(self, rel: str) -> list:
        return parquet.read_table(self.root / rel, columns=["model_id"]).column(0).to_pylist()

    def checked(self, rel: str, want: dict, fix: str = "re-running the build rebuilds it"
                ) -> Path:
        from .opening import verify_file

        verify_file(self.root / rel, want, fix)
        return self.root / rel

    def exists(self, rel: str) -> bool:
        return (self.root / rel).exists()

    @staticmethod
    def damaged(rel: str, exc: Exception) -> Exception:
        """The error a damaged page of `rel` raises: as it is (its fix: status, rebuild)."""
        return exc

    def manifest(self) -> dict | None:
        from ..store.manifest import read_manifest

        return read_manifest(self.root)


class Mirrored:
    """A dataset at a URL, read through a local mirror (store/remote.py)."""

    def __init__(self, url: str, cache: str | Path | None = None):
        from ..store.remote import Remote

        self.remote = Remote(url, cache)
        self.root = self.remote.root

    def name(self, rel: str) -> str:
        return self.remote.name(rel)

    def path(self, rel: str) -> Path:
        return self.remote.root / rel

    def footer(self, rel: str) -> dict:
        return parquet.footer_of(self._open(rel), self.name(rel))

    def model_ids(self, rel: str) -> list:
        return parquet.column_of(self._open(rel), self.name(rel), "model_id")

    def _open(self, rel: str):
        from ..errors import DamagedFileError

        try:
            return self.remote.open_input_file(rel)
        except FileNotFoundError:
            raise DamagedFileError(f"{self.name(rel)}: missing (deleted, or never uploaded); "
                                   f"upload the dataset's every file") from None

    def checked(self, rel: str, want: dict, fix: str = "") -> Path:
        from ..errors import DamagedFileError

        if want.get("sha256") is None:
            raise DamagedFileError(f"{self.name(rel)}: the manifest records no checksum for it; "
                                   f"run `scenegen finalize` on the dataset before uploading it")
        return self.remote.fetch(rel, want)

    def exists(self, rel: str) -> bool:
        return self.remote.exists(rel)

    def damaged(self, rel: str, exc: Exception) -> Exception:
        """A damaged page of the mirror's copy of `rel` (its bytes were checked when fetched:
        the copy changed on this disk since): the copy is removed from the mirror, and the
        error says so and that the next read fetches it again."""
        from ..errors import DamagedFileError

        local = self.path(rel)
        self.remote.forget(rel)
        why = str(exc).split(": ", 1)[-1].split("; ")[0]
        return DamagedFileError(f"{local}: the mirror's copy of {self.name(rel)} is damaged "
                                f"({why}); it is removed from the mirror: read again, and it is "
                                f"fetched afresh from the store")

    def manifest(self) -> dict | None:
        """The manifest, read fresh from the store (a dataset grows), checked for shape."""
        from ..errors import DamagedFileError
        from ..store import paths
        from ..store.manifest import read_manifest

        try:
            data = self.remote.read_bytes(paths.MANIFEST)
        except FileNotFoundError:
            return None
        local = self.path(paths.MANIFEST)
        local.parent.mkdir(parents=True, exist_ok=True)
        try:
            json.loads(data)
        except ValueError:
            raise DamagedFileError(f"{self.name(paths.MANIFEST)}: the dataset manifest is "
                                   f"damaged (not JSON); upload it again") from None
        tmp = local.with_name(f".{local.name}.part{os.getpid()}")
        tmp.write_bytes(data)
        tmp.replace(local)
        return read_manifest(self.root)


def source(root, cache=None):
    """A dataset's files: a Mirrored one for a URL (s3://, gs://, ...), else a Folder."""
    from ..store.remote import is_url

    return Mirrored(str(root), cache) if is_url(root) else Folder(root)
