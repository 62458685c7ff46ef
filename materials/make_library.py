"""Write the material library data files (run once; the JSON it writes is committed).

    python materials/make_library.py

Each entry parameterises one of the procedural node-graph templates in
scenegen/render/materials.py: `wood` (rings and grain), `metal` (Principled metallic with
noise or brushed roughness), `leather` (Voronoi grain bump). Colours are linear RGB.
"""

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent

SPECIES = {  # light, dark (sRGB 0..255), ring scale, distortion, grain
    "oak": ((196, 154, 108), (140, 98, 57), 4.0, 6.0, 40.0),
    "white_oak": ((210, 180, 140), (160, 125, 85), 4.5, 5.0, 45.0),
    "red_oak": ((200, 140, 110), (150, 90, 65), 4.0, 7.0, 40.0),
    "walnut": ((120, 80, 50), (70, 45, 28), 3.0, 5.0, 35.0),
    "maple": ((230, 205, 165), (200, 170, 125), 6.0, 3.0, 60.0),
    "cherry": ((190, 110, 75), (140, 70, 45), 5.0, 4.0, 50.0),
    "birch": ((235, 215, 180), (205, 180, 140), 7.0, 2.5, 70.0),
    "beech": ((220, 170, 125), (185, 130, 90), 6.0, 3.0, 55.0),
    "ash": ((220, 200, 165), (170, 145, 105), 3.5, 6.0, 38.0),
    "pine": ((225, 190, 130), (180, 130, 70), 2.5, 8.0, 30.0),
    "teak": ((175, 125, 75), (125, 85, 45), 4.0, 5.0, 42.0),
    "mahogany": ((150, 75, 50), (100, 45, 30), 5.0, 4.0, 48.0),
    "elm": ((185, 140, 100), (130, 90, 60), 3.0, 9.0, 34.0),
    "hickory": ((210, 170, 125), (150, 105, 70), 3.5, 7.0, 36.0),
    "bamboo": ((225, 195, 135), (190, 155, 95), 12.0, 1.5, 90.0),
}
FINISHES = {  # brightness factor, roughness, saturation factor
    "natural": (1.0, 0.55, 1.0),
    "oiled": (0.8, 0.3, 1.1),
    "weathered": (0.9, 0.8, 0.55),
}


def lin(c, k=1.0, sat=1.0):
    mean = sum(c) / 3.0
    out = []
    for v in c:
        v = mean + (v - mean) * sat
        s = max(0.0, min(1.0, v * k / 255.0))
        out.append(round(s / 12.92 if s <= 0.04045 else ((s + 0.055) / 1.055) ** 2.4, 4))
    return out


def woods():
    out = []
    for name, (light, dark, rings, distortion, grain) in SPECIES.items():
        for fin, (k, rough, sat) in FINISHES.items():
            out.append({"id": f"wood_{name}_{fin}", "template": "wood",
                        "color_light": lin(light, k, sat), "color_dark": lin(dark, k, sat),
                        "ring_scale": rings, "distortion": distortion, "grain_scale": grain,
                        "roughness": rough})
    return out


def objects():
    metals = {  # base colour (sRGB), roughness, brushed
        "steel": ((168, 170, 172), 0.35, False),
        "brushed_stainless": ((190, 190, 192), 0.3, True),
        "aluminium": ((215, 216, 218), 0.3, False),
        "brushed_aluminium": ((220, 220, 222), 0.35, True),
        "brass": ((225, 190, 110), 0.25, False),
        "copper": ((235, 150, 115), 0.3, False),
        "bronze": ((190, 135, 80), 0.4, False),
        "zinc_plated": ((200, 205, 215), 0.2, False),
        "black_oxide": ((45, 45, 48), 0.45, False),
        "galvanised": ((175, 180, 182), 0.55, False),
        "chrome": ((240, 240, 242), 0.05, False),
        "cast_iron": ((90, 90, 92), 0.75, False),
    }
    out = [{"id": f"metal_{n}", "template": "metal", "base_color": lin(c), "roughness": r,
            "brushed": b, "noise_scale": 60.0} for n, (c, r, b) in metals.items()]
    for name in ("oak", "walnut", "maple", "cherry"):
        light, dark, rings, distortion, grain = SPECIES[name]
        out.append({"id": f"wood_{name}", "template": "wood", "color_light": lin(light),
                    "color_dark": lin(dark), "ring_scale": rings * 2, "distortion": distortion,
                    "grain_scale": grain * 2, "roughness": 0.5})
    out.append({"id": "wood_ebony", "template": "wood", "color_light": lin((70, 55, 45)),
                "color_dark": lin((30, 25, 22)), "ring_scale": 9.0, "distortion": 3.0,
                "grain_scale": 80.0, "roughness": 0.35})
    for name, c in {"black": (30, 28, 28), "brown": (100, 60, 35), "tan": (190, 140, 90),
                    "oxblood": (90, 30, 25)}.items():
        out.append({"id": f"leather_{name}", "template": "leather", "base_color": lin(c),
                    "roughness": 0.6, "grain_scale": 180.0, "bump_strength": 0.3})
    return out


if __name__ == "__main__":
    w, o = woods(), objects()
    assert len(w) == 45 and len(o) == 21, (len(w), len(o))
    (HERE / "table_woods.json").write_text(json.dumps({"materials": w}, indent=1) + "\n")
    (HERE / "object_materials.json").write_text(json.dumps({"materials": o}, indent=1) + "\n")
    print(f"{len(w)} table woods, {len(o)} object materials")
