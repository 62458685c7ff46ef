"""The PyBullet client: the only module that imports pybullet.

Below catalog/ (which needs V-HACD for collision shapes) and scene/ (which settles objects),
so neither reaches across the other for it. Every client is created in DIRECT mode with
`deterministicOverlappingPairs` set: the broadphase then hands contact pairs to the solver
sorted, not in the order its pair cache happens to hold them, so two settles of one scene
give identical poses whatever ran before in the process (Kubric's simulator sets it for the
same reason).
"""

from __future__ import annotations

import functools
import subprocess
import sys
import tempfile
from pathlib import Path

from .logs import quiet_c_output


def pybullet():
    """The pybullet module, imported without its banner on stderr."""
    with quiet_c_output(stderr=True):
        import pybullet
    return pybullet


class Client:
    """PyBullet's functions bound to one physics client: its `physicsClientId` given once
    (as Kubric's simulator binds it), constants passed through."""

    def __init__(self, p, client: int):
        self._p, self.id = p, client

    def __getattr__(self, name: str):
        f = getattr(self._p, name)
        return functools.partial(f, physicsClientId=self.id) if callable(f) else f


def connect() -> Client:
    """A new DIRECT client with deterministic overlapping pairs (call `.disconnect()`)."""
    p = pybullet()
    b = Client(p, p.connect(p.DIRECT))
    b.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
    return b


def convex_decomposition(mesh, out_path: Path, resolution: int = 20_000, depth: int = 10,
                         timeout_s: float = 60.0) -> tuple[int, str]:
    """V-HACD (pybullet's) of a trimesh mesh into `out_path` (OBJ, one object per part).

    V-HACD's run time varies wildly with the shape (a thin washer took 2 minutes at default
    settings here), so it runs in a child process with a time limit; past it, or on failure,
    the convex hull is written instead. Returns (part count, note; "" when all went well).
    """
    out_path = Path(out_path)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "in.obj"
        mesh.export(src)
        cmd = [sys.executable, "-m", "scenegen.bullet", "vhacd", str(src), str(out_path),
               str(int(resolution)), str(int(depth))]
        note = ""
        try:
            subprocess.run(cmd, timeout=timeout_s, check=True, capture_output=True)
        except subprocess.TimeoutExpired:
            note = f"convex decomposition exceeded {timeout_s:.0f} s: convex hull used"
        except subprocess.CalledProcessError as exc:
            note = f"convex decomposition failed ({exc.returncode}): convex hull used"
    text = out_path.read_text() if out_path.exists() and not note else ""
    n = sum(1 for line in text.splitlines() if line.startswith("o "))
    if n == 0:
        mesh.convex_hull.export(out_path)
        n, note = 1, note or "convex decomposition produced nothing: convex hull used"
    return n, note


def _vhacd_main(src: str, dst: str, resolution: str, depth: str) -> None:
    p = pybullet()
    with quiet_c_output(stderr=True):
        p.vhacd(src, dst, dst + ".log", resolution=int(resolution), depth=int(depth), pca=1,
                maxNumVerticesPerCH=32)
    Path(dst + ".log").unlink(missing_ok=True)


if __name__ == "__main__":
    if len(sys.argv) == 6 and sys.argv[1] == "vhacd":
        _vhacd_main(*sys.argv[2:])
    else:
        sys.exit("usage: python -m scenegen.bullet vhacd IN.obj OUT.obj RESOLUTION DEPTH")
