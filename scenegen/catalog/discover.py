"""Which files of a models folder are candidate models: every regular file, hidden files,
companions (.mtl) and Python caches left out, symlinks leading outside refused, anything
that is no regular file (a FIFO, socket, device) rejected without being opened."""

from __future__ import annotations

import os
from pathlib import Path

from .. import resources
from . import cad

DEMO_DIR = Path(str(resources.path(resources.DEMO_MODELS, "")))


DEMO_LABELS = Path(str(resources.path(resources.MANIFESTS, "demo_symmetry_labels.json")))


_SKIP_NAMES = {"make_demo_models.py", "__init__.py"}


def discover(root: Path) -> list[tuple[str, Path | None, str | None]]:
    """(relative path, real path or None, rejection reason or None) for every file under root."""
    root = root.resolve()
    found = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        # Python's byte-code caches and hidden folders are never models (an installed
        # package's demo folder has a __pycache__)
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__" and not d.startswith("."))
        for d in list(dirnames):
            full = Path(dirpath) / d
            if full.is_symlink():
                rel = full.relative_to(root).as_posix()
                target = _resolve(full)
                if target is None:
                    found.append((rel, None, "symlinked folder is a symlink loop"))
                elif not _inside(target, root):
                    found.append((rel, None, "symlinked folder leads outside the models folder"))
                dirnames.remove(d)
        for name in sorted(filenames):
            full = Path(dirpath) / name
            rel = full.relative_to(root).as_posix()
            if (name.startswith(".") or name in _SKIP_NAMES
                    or Path(name).suffix.lower() in cad.COMPANION_EXTENSIONS):
                continue
            why = _refused_file(full, root)
            found.append((rel, None, why) if why is not None else (rel, full, None))
    return found


def _refused_file(full: Path, root: Path) -> str | None:
    """Why a file under the models folder is not read (a symlink loop, one leading outside
    or broken, no regular file), or None."""
    if full.is_symlink():
        target = _resolve(full)
        if target is None:
            return ("symlink loop (it points at itself through other links); remove it or "
                    "point it at a file")
        if not _inside(target, root):
            return "symlink leads outside the models folder; copy the file in instead"
        if not target.exists():
            return "broken symlink"
    kind = _not_a_file(full)
    return f"not a regular file ({kind}); only files are read" if kind is not None else None


def _not_a_file(path: Path) -> str | None:
    """What `path` is when it is no regular file (a FIFO, socket or device: opening or
    hashing one can block forever), or None. Never opens it."""
    import stat

    try:
        mode = path.stat().st_mode
    except OSError as exc:
        return f"cannot be read: {exc.strerror or exc}"
    if stat.S_ISREG(mode):
        return None
    return ("a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a file")


def _resolve(path: Path) -> Path | None:
    """The real path of a symlink, or None for a loop (Path.resolve raises RuntimeError)."""
    try:
        return path.resolve()
    except (RuntimeError, OSError):
        return None


def _inside(path: Path, root: Path) -> bool:
    try:
        path.relative_to(root)
        return True
    except ValueError:
        return False
