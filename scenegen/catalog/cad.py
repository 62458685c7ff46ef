"""Reading CAD and mesh files into one triangle mesh, in metres, with the declared units.

STEP and IGES go through OpenCASCADE (cascadio, which hands back GLB); meshes through trimesh.
Every failure is a `ModelLoadError` whose message names the file and, where there is one, the
fix. Nothing here executes code from the file: formats that can (.blend, scripts) are refused
by extension before any reader sees them.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from ..errors import ModelLoadError
from ..logs import quiet_c_output

FORMATS = {
    ".step": "step", ".stp": "step", ".iges": "iges", ".igs": "iges",
    ".stl": "stl", ".obj": "obj", ".ply": "ply", ".off": "off",
    ".glb": "glb", ".gltf": "gltf",
}
# Files that accompany a model (materials, textures, glTF buffers, readmes): not models.
COMPANION_EXTENSIONS = {".mtl", ".png", ".jpg", ".jpeg", ".tga", ".bmp", ".tif", ".tiff",
                        ".bin", ".txt", ".md", ".pdf", ".json"}
# Formats that can carry scripts or are executables: never opened.
CODE_EXTENSIONS = {".blend", ".blend1", ".py", ".pyc", ".sh", ".bat", ".exe", ".dll", ".so",
                   ".ma", ".mb", ".max", ".fbx", ".usd", ".usda", ".usdc", ".usdz", ".js"}
UNIT_TO_M = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "inch": 0.0254, "in": 0.0254, "ft": 0.3048,
             "um": 1e-6}
# glTF is Y up; our model frames are Z up.
Y_UP_TO_Z_UP = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


@dataclass
class Loaded:
    mesh: trimesh.Trimesh  # metres, file axes (glTF already turned Z up)
    units: str  # units the geometry was in: declared by the file, or the default applied
    units_source: str  # "declared" | "format" (glTF: metres) | "default"
    n_bodies: int
    notes: list[str] = field(default_factory=list)
    # 4x4 from the file's own coordinates to `mesh` (metres; glTF also turned Z up)
    file_to_mesh: np.ndarray = field(default_factory=lambda: np.eye(4))


def format_of(path: Path) -> str | None:
    return FORMATS.get(path.suffix.lower())


def step_units(text: str) -> str | None:
    """Length unit a STEP file declares, from its SI_UNIT / CONVERSION_BASED_UNIT entities."""
    if re.search(r"CONVERSION_BASED_UNIT\s*\(\s*'INCH'", text, re.I):
        return "inch"
    for m in re.finditer(r"SI_UNIT\s*\(\s*([.$A-Z]*)\s*,\s*\.METRE\.\s*\)", text, re.I):
        prefix = m.group(1).strip(".").upper()
        return {"MILLI": "mm", "CENTI": "cm", "MICRO": "um", "$": "m", "": "m"}.get(prefix, "m")
    return None


def iges_units(text: str) -> str | None:
    """Length unit an IGES file declares: global section parameter 14 (unit flag)."""
    glob = "".join(line[:72] for line in text.splitlines() if len(line) >= 73 and line[72] == "G")
    if not glob:
        return None
    pdelim, rdelim = ",", ";"
    if glob.startswith("1H"):
        pdelim = glob[2]
    params, i, cur = [], 0, ""
    while i < len(glob):  # split on delimiters, skipping Hollerith strings (nHxxxx)
        h = re.match(r"(\d+)H", glob[i:])
        if h and cur == "":
            n = int(h.group(1))
            start = i + len(h.group(0))
            cur = glob[start:start + n]
            i = start + n
            continue
        c = glob[i]
        if c in (pdelim, rdelim):
            params.append(cur)
            cur = ""
            if c == rdelim:
                break
        else:
            cur += c
        i += 1
    try:
        flag = int(float(params[13]))
    except (IndexError, ValueError):
        return None
    return {1: "inch", 2: "mm", 4: "ft", 6: "m", 10: "cm", 11: "um"}.get(flag)


# BREP formats read by OpenCASCADE: (declared-unit parser, factor of what it hands over to
# metres (STEP comes in metres, IGES in mm), reason when it yields nothing)
_BREP = {
    "step": (step_units, 1.0, "no solids in file (is it a drawing export, or truncated?)"),
    "iges": (iges_units, 1e-3, "OpenCASCADE could not read this IGES file (truncated or not "
                               "IGES?)"),
}


def _meshes_of(obj) -> list[trimesh.Trimesh]:
    if isinstance(obj, trimesh.Scene):
        if not obj.geometry:
            return []
        dumped = obj.dump(concatenate=False) if hasattr(obj, "dump") else []
        return [g for g in dumped if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    if isinstance(obj, trimesh.Trimesh):
        return [obj] if len(obj.faces) else []
    return []


def load(path: str | Path, default_units: str = "mm") -> Loaded:
    """Read one model file into a single mesh in metres (several bodies merged)."""
    path = Path(path)
    fmt = format_of(path)
    if fmt is None:
        raise ModelLoadError(path, f"unknown extension {path.suffix!r} "
                             f"(readable: {', '.join(sorted(FORMATS))})")
    if default_units not in UNIT_TO_M:
        raise ModelLoadError(path, f"unknown default unit {default_units!r} "
                             f"(choose from {', '.join(UNIT_TO_M)})")
    data = path.read_bytes()
    if not data.strip():
        raise ModelLoadError(path, "empty file")
    notes: list[str] = []
    meshes, units, units_source, to_m = _read_meshes(path, fmt, data, default_units, notes)
    if not meshes:
        hint = " (is it a drawing export?)" if fmt in ("step", "iges") else ""
        raise ModelLoadError(path, f"no solids or triangles in file{hint}")
    mesh = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64) * to_m,
                           np.asarray(mesh.faces), process=False)
    # the readers hand over metres (STEP), mm (IGES) or the file's numbers (meshes); the
    # file's own numbers are in `units`
    file_to_mesh = np.diag([UNIT_TO_M[units]] * 3 + [1.0])
    if fmt in ("glb", "gltf"):
        file_to_mesh = Y_UP_TO_Z_UP.copy()
    n_bodies = len(meshes)
    if fmt == "obj":  # trimesh joins OBJ objects that share a material; count them here
        n_bodies = max(n_bodies, len(re.findall(rb"^o\s", data, re.M)))
    if n_bodies > 1:
        notes.append(f"{n_bodies} bodies merged into one rigid body")
    return Loaded(mesh=mesh, units=units, units_source=units_source,
                  n_bodies=n_bodies, notes=notes, file_to_mesh=file_to_mesh)


def _read_meshes(path: Path, fmt: str, data: bytes, default_units: str, notes: list[str]):
    """The file's meshes by its reader, one branch per family of formats, each with its own
    units rule: (meshes, units, units source, factor to metres of the meshes' numbers)."""
    try:
        if fmt in _BREP:
            import cascadio

            parse_units, to_m, empty_reason = _BREP[fmt]
            text = data[:2_000_000].decode("latin-1")
            if fmt == "step" and "ISO-10303-21" not in text[:200]:
                raise ModelLoadError(path, "not a STEP file (no ISO-10303-21 header)")
            declared = parse_units(text)
            units, units_source = (declared, "declared") if declared else ("mm", "default")
            with quiet_c_output(stderr=True):  # OpenCASCADE's own messages
                glb = cascadio.load(data, file_type=fmt)
            if not glb:
                raise ModelLoadError(path, empty_reason)
            meshes = _meshes_of(trimesh.load(io.BytesIO(glb), file_type="glb"))
        elif fmt in ("glb", "gltf"):
            obj = trimesh.load(io.BytesIO(data), file_type=fmt) if fmt == "glb" else trimesh.load(path)
            meshes = _meshes_of(obj)
            for m in meshes:
                m.apply_transform(Y_UP_TO_Z_UP)
            units, units_source, to_m = "m", "format", 1.0
            notes.append("glTF Y-up turned Z-up")
        else:
            obj = trimesh.load(io.BytesIO(data), file_type=fmt, process=False,
                               force="scene" if fmt == "obj" else None)
            meshes = _meshes_of(obj)
            units, units_source, to_m = default_units, "default", UNIT_TO_M[default_units]
    except ModelLoadError:
        raise
    except Exception as exc:  # noqa: BLE001 (trimesh's and gmsh's readers raise anything on
        # broken input; the message keeps the error's type and first line)
        msg = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise ModelLoadError(path, f"unreadable {fmt.upper()} file ({msg}); is it truncated "
                             f"or another format?") from None
    return meshes, units, units_source, to_m


# bounding-box diagonals of real hardware parts, metres: a washer of 2 mm to a 5 m beam
PLAUSIBLE_DIAGONAL_M = (0.002, 5.0)


def units_hint(diagonal_m: float, units: str, units_source: str) -> str:
    """A warning when a part's size read in `units` is implausible for hardware and another
    unit makes it plausible ("" otherwise): the likely unit, and the flag that sets it."""
    lo, hi = PLAUSIBLE_DIAGONAL_M
    if lo <= diagonal_m <= hi or diagonal_m <= 0:
        return ""
    raw = diagonal_m / UNIT_TO_M[units]
    fits = [u for u, f in UNIT_TO_M.items() if u != units and 0.005 <= raw * f <= 1.0]
    size = f"{diagonal_m * 1000:.3g} mm" if diagonal_m < 1 else f"{diagonal_m:.3g} m"
    where = "as the file declares" if units_source == "declared" else f"read as {units}"
    likely = (f"; it is {raw * UNIT_TO_M[fits[0]] * 1000:.3g} mm if the file is in {fits[0]}"
              + (f" (--units {fits[0]})" if units_source == "default" else
                 " (its declared unit may be wrong)")) if fits else ""
    return f"bounding-box diagonal {size} {where}: wrong units?{likely}"

