"""Which optional parts of scenegen are installed, and the one-line error when one is not.

`pip install scenegen` is the reader and the light tools; the pipeline needs the `build`
extra (Blender, PyBullet, trimesh, OpenCASCADE, ...), the QA report the `qa` extra. Modules
are looked up with `importlib.util.find_spec`, which finds them without importing them
(importing bpy alone takes seconds).
"""

from __future__ import annotations

import importlib.util

from .errors import UsageError

# extra -> the modules it provides that scenegen imports (import names, not package names)
MODULES = {
    "build": ("bpy", "pybullet", "trimesh", "cascadio", "embreex", "OpenEXR", "manifold3d",
              "fast_simplification", "cv2", "matplotlib", "jinja2"),
    "qa": ("cv2", "matplotlib", "jinja2"),
    "png": ("cv2",),
}
WHY = {"build": " (Python 3.11 only: bpy 5.0 is built for it)", "qa": "", "png": ""}


class MissingExtra(UsageError):
    """A command that needs an extra this installation does not have (exit 2)."""


def missing(extra: str) -> list[str]:
    """The modules of `extra` that cannot be found here."""
    return [m for m in MODULES[extra] if importlib.util.find_spec(m) is None]


def require(extra: str, command: str) -> None:
    """Raise MissingExtra, naming what is missing and the install command, unless every
    module of `extra` is present."""
    gone = missing(extra)
    if gone:
        raise MissingExtra(f"scenegen {command} needs the {extra} extra, which is not installed "
                           f"(missing: {', '.join(gone)}); install it with: "
                           f"pip install \"scenegen[{extra}]\"{WHY[extra]}")
