"""Generate the bundled demo parts (run once; the PLY files it writes are committed).

    pip install manifold3d && python -m scenegen.demo_models.make_demo_models

Each part is a solid built from CSG primitives with manifold3d, in millimetres (as catalogue
parts are), with its axis of rotational symmetry along Z. The symmetry orders about the model
axes X, Y, Z, measured from the bounding-box centre, go to manifests/demo_symmetry_labels.json
(the L bracket's 2-fold axis is the diagonal of its XZ plane: ingest re-expresses it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
MANIFEST = HERE.parents[2] / "manifests" / "demo_symmetry_labels.json"
SEG = 48  # segments of a round surface
ABOUT = ('Hand-labelled symmetry orders (X, Y, Z; 0 = infinite) of the bundled demo models, keyed '
         "by path relative to the models folder. Orders are about the model's symmetry frame (Z "
         'the axis of highest order, X a 2-fold axis orthogonal to it where there is one; the '
         'source axes when the part is aligned with them). Labels take precedence over estimated '
         'orders; a disagreement is reported by ingest.')


def prism(n_sides: int, circumradius: float, height: float, phase: float = 0.0) -> m3.Manifold:
    pts = [(circumradius * math.cos(phase + 2 * math.pi * k / n_sides),
            circumradius * math.sin(phase + 2 * math.pi * k / n_sides)) for k in range(n_sides)]
    return m3.Manifold.extrude(m3.CrossSection([pts]), height)


def cyl(r: float, h: float, z0: float = 0.0, r_top: float | None = None) -> m3.Manifold:
    return m3.Manifold.cylinder(h, r, r if r_top is None else r_top, SEG).translate((0, 0, z0))


def box(x: float, y: float, z: float, at=(0.0, 0.0, 0.0)) -> m3.Manifold:
    return m3.Manifold.cube((x, y, z), True).translate(at)


def hex_nut():
    return prism(6, 8.0, 6.5) - cyl(4.2, 20, -5)


def square_nut():
    return prism(4, 8.0 * math.sqrt(2), 5.0, phase=math.pi / 4) - cyl(3.4, 20, -5)


def plain_washer():
    return cyl(9.0, 1.6) - cyl(4.3, 10, -5)


def hex_bolt():
    return prism(6, 7.5, 5.3) + cyl(4.0, 30, 5.3)


def socket_cap_screw():
    head = cyl(6.5, 8.0) - prism(6, 3.2, 5.0).translate((0, 0, 3.01))
    return head.translate((0, 0, 25)) + cyl(4.0, 25)


def l_bracket():
    legs = box(40, 20, 4, at=(20, 0, 2)) + box(4, 20, 40, at=(2, 0, 20))
    hole = m3.Manifold.cylinder(20, 2.6, 2.6, SEG)
    legs = legs - hole.translate((25, 0, -5))
    legs = legs - hole.rotate((0, 90, 0)).translate((-5, 0, 25))
    return legs


def tube_spacer():
    return cyl(6.0, 20.0) - cyl(3.5, 30, -5)


def t_fitting():
    run = cyl(8, 50, -25).rotate((0, 90, 0))
    branch = cyl(8, 25)
    bore_run = cyl(5.5, 60, -30).rotate((0, 90, 0))
    bore_branch = cyl(5.5, 30)
    return (run + branch) - bore_run - bore_branch


def wing_nut():
    hub = cyl(6.0, 10.0, r_top=5.0)
    wing = m3.Manifold.hull(box(2.5, 2.5, 4, at=(6.5, 0, 2)) + box(2.5, 2.5, 2, at=(15, 0, 13)))
    wing = wing + m3.Manifold.hull(box(2.5, 2.5, 4, at=(5.0, 0, 8)) + box(2.5, 2.5, 2, at=(15, 0, 13)))
    wings = m3.Manifold.hull(wing.scale((1, 1, 1)))
    wings = wings + wings.rotate((0, 0, 180))
    return (hub + wings) - cyl(2.6, 30, -5)


def flanged_bushing():
    return (cyl(6.0, 16.0) + cyl(10.0, 2.5)) - cyl(4.0, 30, -5)


def dowel_pin():
    return cyl(3.0, 1.0, r_top=4.0) + cyl(4.0, 28.0, 1.0) + cyl(4.0, 1.0, 29.0, r_top=3.0)


# name -> (builder, symmetry orders about X, Y, Z; 0 = infinite)
PARTS = {
    "hex_nut": (hex_nut, [2, 2, 6]),
    "square_nut": (square_nut, [2, 2, 4]),
    "plain_washer": (plain_washer, [2, 2, 0]),
    "hex_bolt": (hex_bolt, [1, 1, 6]),
    "socket_cap_screw": (socket_cap_screw, [1, 1, 6]),
    "l_bracket": (l_bracket, [1, 1, 2]),  # 2-fold about the XZ diagonal (legs swap)
    "tube_spacer": (tube_spacer, [2, 2, 0]),
    "t_fitting": (t_fitting, [1, 1, 2]),
    "wing_nut": (wing_nut, [1, 1, 2]),
    "flanged_bushing": (flanged_bushing, [1, 1, 0]),
    "dowel_pin": (dowel_pin, [2, 2, 0]),
}


def to_trimesh(solid: m3.Manifold) -> trimesh.Trimesh:
    mesh = solid.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def main() -> None:
    entries = {}
    for name, (build, orders) in PARTS.items():
        mesh = to_trimesh(build())
        assert mesh.is_watertight, name
        path = HERE / f"{name}.ply"
        mesh.export(path)
        entries[f"{name}.ply"] = {"sym_orders": orders, "units": "mm",
                                  "description": name.replace("_", " ")}
        print(f"{path.name}: {len(mesh.faces)} faces, extents {np.round(mesh.extents, 2)} mm")
    MANIFEST.parent.mkdir(exist_ok=True)
    doc = {"about": ABOUT,
           "models": entries}
    MANIFEST.write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
