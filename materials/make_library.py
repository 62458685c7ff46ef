"""Write the material library data files (run once; the JSON it writes is committed).

    python materials/make_library.py

Each entry parameterises one of the procedural node-graph templates in
scenegen/render/materials.py: `wood` (boards: rings around a log axis, grain along the board,
board-to-board colour, seams, bump), `metal` (Principled metallic with noise roughness,
anisotropic where brushed), `leather` (Voronoi grain bump), `plastic` (moulded plastics and
rubbers). Colours are linear RGB.
"""

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent

# light, dark (sRGB 0..255); rings per metre; ring wander (in rings); grain streaks per metre;
# board width (m); latewood sharpness (1 soft .. 6 sharp dark bands); board-to-board variation
SPECIES = {
    "oak": ((196, 154, 108), (120, 82, 45), 260, 0.8, 900, 0.14, 2.5, 0.18),
    "white_oak": ((212, 184, 146), (150, 115, 78), 300, 0.7, 1000, 0.16, 2.5, 0.15),
    "red_oak": ((200, 140, 110), (135, 80, 58), 240, 0.9, 850, 0.13, 2.5, 0.2),
    "walnut": ((124, 84, 54), (62, 40, 25), 300, 0.6, 700, 0.12, 2.0, 0.22),
    "maple": ((232, 208, 170), (196, 160, 115), 520, 0.35, 1500, 0.09, 1.5, 0.1),
    "cherry": ((192, 112, 78), (132, 66, 42), 420, 0.45, 1200, 0.11, 1.8, 0.18),
    "birch": ((236, 218, 184), (200, 172, 130), 600, 0.3, 1600, 0.1, 1.4, 0.08),
    "beech": ((222, 172, 128), (176, 122, 84), 480, 0.4, 1300, 0.12, 1.6, 0.12),
    "ash": ((222, 202, 168), (150, 122, 84), 180, 0.7, 800, 0.15, 3.5, 0.12),
    "pine": ((228, 194, 134), (168, 112, 55), 110, 1.0, 600, 0.2, 5.0, 0.2),
    "teak": ((176, 126, 76), (112, 74, 38), 280, 0.6, 900, 0.16, 2.2, 0.15),
    "mahogany": ((152, 76, 50), (92, 40, 26), 380, 0.5, 1100, 0.18, 1.8, 0.15),
    "elm": ((186, 142, 102), (118, 80, 52), 160, 1.2, 700, 0.15, 3.0, 0.2),
    "hickory": ((212, 172, 128), (136, 92, 60), 200, 0.9, 800, 0.12, 2.8, 0.3),
    "bamboo": ((226, 196, 138), (184, 146, 88), 900, 0.1, 2500, 0.03, 1.2, 0.12),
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
    for k_sp, (name, (light, dark, rings, wander, grain, board, sharp, var)) in enumerate(
            SPECIES.items()):
        for k_fin, (fin, (k, rough, sat)) in enumerate(FINISHES.items()):
            out.append({"id": f"wood_{name}_{fin}", "template": "wood",
                        "color_light": lin(light, k, sat), "color_dark": lin(dark, k, sat),
                        "ring_density": rings, "distortion": wander,
                        # streaks a table camera resolves (~1 mm a pixel at 0.75 m): finer
                        # grain is sub-pixel noise that only slows adaptive sampling
                        "grain_scale": round(grain * 0.35, 1),
                        "plank_width_m": board, "latewood_sharpness": sharp,
                        "board_variation": var, "log_depth_m": 0.15 + 0.05 * k_fin,
                        "board_angle_deg": (37 * k_sp + 61 * k_fin) % 180,
                        "bump_strength": 0.25 if fin == "weathered" else 0.0,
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
        "zinc_plated": ((200, 205, 215), 0.2, False),
        "black_oxide": ((45, 45, 48), 0.45, False),
        "galvanised": ((175, 180, 182), 0.55, False),
        "chrome": ((240, 240, 242), 0.05, False),
    }
    out = [{"id": f"metal_{n}", "template": "metal", "base_color": lin(c), "roughness": r,
            "brushed": b, "noise_scale": 60.0} for n, (c, r, b) in metals.items()]
    for name in ("oak", "walnut", "maple"):  # one solid board: no seams on a part
        light, dark, rings, wander, grain, _, sharp, _ = SPECIES[name]
        out.append({"id": f"wood_{name}", "template": "wood", "color_light": lin(light),
                    "color_dark": lin(dark), "ring_density": rings, "distortion": wander,
                    "grain_scale": grain, "plank_width_m": 1000.0, "latewood_sharpness": sharp,
                    "board_variation": 0.0, "log_depth_m": 0.08, "board_angle_deg": 0.0,
                    "turn": 0.0, "bump_strength": 0.0, "roughness": 0.5})
    for name, c in {"black": (30, 28, 28), "brown": (100, 60, 35)}.items():
        out.append({"id": f"leather_{name}", "template": "leather", "base_color": lin(c),
                    "roughness": 0.6, "grain_scale": 180.0, "bump_strength": 0.3})
    plastics = {  # sRGB, roughness, specular, bump: moulded nylon / ABS / acetal / PVC
        "plastic_nylon_white": ((236, 232, 220), 0.45, 0.5, 0.0),
        "plastic_abs_black": ((26, 26, 28), 0.35, 0.5, 0.0),
        "plastic_acetal_natural": ((240, 238, 228), 0.3, 0.5, 0.0),
        "plastic_pvc_grey": ((120, 124, 128), 0.5, 0.45, 0.0),
        "rubber_black": ((22, 22, 22), 0.88, 0.3, 0.05),
        "rubber_nitrile_blue": ((40, 70, 150), 0.8, 0.3, 0.05),
    }
    out += [{"id": n, "template": "plastic", "base_color": lin(c), "roughness": r,
             "specular": sp, "bump_strength": b, "noise_scale": 300.0}
            for n, (c, r, sp, b) in plastics.items()]
    return out


def surfaces():
    """What parts lie on besides wood: steel plate, mats, board, concrete, bin floors, felt
    (sRGB colours, roughness, specular, bump, noise or grain scale per metre)."""
    out = [  # metals: plain, galvanised (coarse blotches: the spangle)
        {"id": "surface_steel_plate", "template": "metal", "base_color": lin((165, 168, 170)),
         "roughness": 0.4, "brushed": False, "noise_scale": 60.0},
        {"id": "surface_steel_galvanised", "template": "metal", "base_color": lin((175, 180, 182)),
         "roughness": 0.6, "brushed": False, "noise_scale": 15.0}]
    plastics = {  # painted steel and MDF, mats, concrete, bin floors, cardboard
        # sRGB, roughness, specular, bump, noise scale per metre, colour variation
        "surface_steel_painted_grey": ((110, 115, 118), 0.45, 0.5, 0.02, 300.0, 0.0),
        "surface_steel_painted_green": ((60, 95, 70), 0.45, 0.5, 0.02, 300.0, 0.0),
        "surface_rubber_mat_black": ((30, 30, 30), 0.9, 0.3, 0.15, 200.0, 0.15),
        "surface_esd_mat_blue": ((70, 110, 150), 0.75, 0.35, 0.03, 300.0, 0.1),
        "surface_esd_mat_grey": ((120, 125, 128), 0.75, 0.35, 0.03, 300.0, 0.1),
        "surface_mdf_painted_white": ((225, 222, 215), 0.6, 0.4, 0.01, 300.0, 0.0),
        "surface_mdf_painted_black": ((35, 35, 37), 0.55, 0.4, 0.01, 300.0, 0.0),
        "surface_mdf_raw": ((170, 130, 90), 0.8, 0.3, 0.04, 800.0, 0.25),
        "surface_concrete": ((150, 148, 142), 0.92, 0.3, 0.3, 150.0, 0.45),
        "surface_concrete_dark": ((95, 95, 92), 0.9, 0.3, 0.3, 150.0, 0.45),
        "surface_bin_floor_blue": ((40, 80, 160), 0.5, 0.5, 0.02, 300.0, 0.0),
        "surface_bin_floor_red": ((170, 40, 35), 0.5, 0.5, 0.02, 300.0, 0.0),
        "surface_bin_floor_yellow": ((220, 180, 40), 0.5, 0.5, 0.02, 300.0, 0.0),
        "surface_bin_floor_grey": ((90, 92, 95), 0.5, 0.5, 0.02, 300.0, 0.0),
        "surface_cardboard": ((185, 145, 100), 0.85, 0.3, 0.08, 600.0, 0.3),
    }
    out += [{"id": n, "template": "plastic", "base_color": lin(c), "roughness": r,
             "specular": sp, "bump_strength": b, "noise_scale": s,
             **({"color_variation": v} if v else {})}
            for n, (c, r, sp, b, s, v) in plastics.items()]
    fibrous = {  # felt: Voronoi grain
        "surface_felt_grey": ((100, 100, 104), 0.95, 1500.0, 0.15),
        "surface_felt_green": ((40, 90, 55), 0.95, 1500.0, 0.15),
    }
    out += [{"id": n, "template": "leather", "base_color": lin(c), "roughness": r,
             "grain_scale": g, "bump_strength": b} for n, (c, r, g, b) in fibrous.items()]
    return out


def finishes():
    """The finishes fasteners and machined parts ship in (sRGB colours, roughness)."""
    metals = {
        "zinc_clear": ((200, 205, 215), 0.25, False, 60.0),
        "zinc_yellow_chromate": ((215, 190, 110), 0.3, False, 60.0),
        "black_oxide_oiled": ((40, 40, 44), 0.3, False, 60.0),
        "black_oxide_matte": ((50, 50, 52), 0.6, False, 60.0),
        "stainless": ((190, 190, 193), 0.28, False, 60.0),
        "stainless_turned": ((185, 185, 188), 0.35, True, 60.0),
        "brass_bright": ((225, 190, 110), 0.2, False, 60.0),
        "bronze": ((180, 120, 70), 0.35, False, 60.0),
        "anodised_clear": ((200, 202, 206), 0.4, False, 60.0),
        "anodised_black": ((30, 30, 33), 0.4, False, 60.0),
        "anodised_red": ((160, 30, 35), 0.4, False, 60.0),
        "anodised_blue": ((40, 70, 160), 0.4, False, 60.0),
        "anodised_gold": ((200, 160, 70), 0.4, False, 60.0),
        "anodised_green": ((40, 120, 60), 0.4, False, 60.0),
        "galvanised_hot_dip": ((170, 175, 178), 0.6, False, 20.0),
    }
    out = [{"id": f"finish_{n}", "template": "metal", "base_color": lin(c), "roughness": r,
            "brushed": b, "noise_scale": s} for n, (c, r, b, s) in metals.items()]
    plastics = {  # powder coat and engineering plastics in their usual colours
        "powder_coat_black": ((25, 25, 27), 0.5, 0.5),
        "powder_coat_red": ((170, 30, 30), 0.5, 0.5),
        "powder_coat_grey": ((130, 132, 135), 0.5, 0.5),
        "nylon_natural": ((235, 230, 215), 0.45, 0.5),
        "nylon_black": ((30, 30, 30), 0.5, 0.5),
        "acetal_black": ((20, 20, 22), 0.3, 0.5),
        "ptfe_white": ((245, 245, 240), 0.55, 0.4),
        "peek_tan": ((190, 160, 120), 0.4, 0.5),
        "hdpe_white": ((230, 230, 225), 0.5, 0.45),
    }
    out += [{"id": f"finish_{n}", "template": "plastic", "base_color": lin(c), "roughness": r,
             "specular": sp, "bump_strength": 0.0, "noise_scale": 300.0}
            for n, (c, r, sp) in plastics.items()]
    return out


if __name__ == "__main__":
    w, o, s, f = woods(), objects(), surfaces(), finishes()
    assert len(w) == 45 and len(o) == 21, (len(w), len(o))
    (HERE / "table_woods.json").write_text(json.dumps({"materials": w}, indent=1) + "\n")
    (HERE / "object_materials.json").write_text(json.dumps({"materials": o}, indent=1) + "\n")
    (HERE / "table_surfaces.json").write_text(json.dumps({"materials": s}, indent=1) + "\n")
    (HERE / "finishes.json").write_text(json.dumps({"materials": f}, indent=1) + "\n")
    print(f"{len(w)} table woods, {len(o)} object materials, {len(s)} surfaces, {len(f)} finishes")
