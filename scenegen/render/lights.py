"""A rig's lights and world as Blender objects and nodes (the rig: appearance/rig.py). Each
kind of light (appearance/rig.py KINDS) has its entry in `BLENDER`: what its Blender light
sets beyond the colour, power and position every light has."""

from __future__ import annotations

import math

from ..appearance import rig

# a sun's irradiance (W/m^2) per watt of a point light giving the same on a plane 1 m below
# it, measured in Cycles 5.0 (a white diffuse plane, no bounces: 0.0740; 1 / (4 pi) = 0.0796)
SUN_W_M2_PER_W = 0.074


def _point(data, lt: rig.Light) -> None:
    data.shadow_soft_size = lt.radius_m


def _spot(data, lt: rig.Light) -> None:
    data.shadow_soft_size = lt.radius_m
    data.spot_size = math.radians(lt.cone_deg)
    data.spot_blend = 0.15


def _area(data, lt: rig.Light) -> None:
    data.shape = "SQUARE"
    data.size = lt.size_m


def _sun(data, lt: rig.Light) -> None:  # the irradiance a point light of this power gives at
    data.energy = lt.power_w * SUN_W_M2_PER_W / max(lt.position[2], 0.1) ** 2  # its height
    data.angle = math.radians(lt.angle_deg)


BLENDER = {"point": _point, "area": _area, "spot": _spot, "sun": _sun}  # by rig.KINDS' names


def light_object(bpy, k: int, lt: rig.Light):
    """One light: its kind, colour, power and its kind's own settings (`BLENDER`), aimed at
    its target if it has one."""
    from mathutils import Vector

    data = bpy.data.lights.new(f"light{k}", type=lt.kind.upper())
    data.color = lt.color
    data.energy = lt.power_w
    BLENDER[lt.kind](data, lt)
    ob = bpy.data.objects.new(f"light{k}", data)
    ob.location = lt.position
    if lt.target is not None:  # lights shine down their -Z
        aim = Vector(lt.target) - Vector(lt.position)
        ob.rotation_mode = "QUATERNION"
        ob.rotation_quaternion = aim.to_track_quat("-Z", "Y")
    return ob


class WorldNodes:
    """The scene's world: a Background node, and the gradient's nodes made on first use."""

    def __init__(self, bpy, scene):
        world = bpy.data.worlds.new("scenegen-world")
        world.use_nodes = True
        scene.world = world
        self.scene = scene
        self._background = world.node_tree.nodes["Background"]
        self._gradient = None

    def set(self, world: rig.World) -> None:
        """A plain world of one colour, or a sky-to-ground gradient (no texture: the dot of
        the view direction with the bright side's direction, mapped from ground to sky
        colour)."""
        nt = self.scene.world.node_tree
        bg = self._background
        for link in list(bg.inputs["Color"].links):
            nt.links.remove(link)
        if world.kind == "plain":
            bg.inputs["Color"].default_value = (*world.color, 1.0)
            bg.inputs["Strength"].default_value = world.strength
            return
        if self._gradient is None:
            coord = nt.nodes.new("ShaderNodeTexCoord")
            dot = nt.nodes.new("ShaderNodeVectorMath")
            dot.operation = "DOT_PRODUCT"
            ramp = nt.nodes.new("ShaderNodeMapRange")
            ramp.inputs["From Min"].default_value = -1.0
            mix = nt.nodes.new("ShaderNodeMix")
            mix.data_type = "RGBA"
            nt.links.new(coord.outputs["Generated"], dot.inputs[0])
            nt.links.new(dot.outputs["Value"], ramp.inputs["Value"])
            nt.links.new(ramp.outputs["Result"], mix.inputs[0])  # Factor
            self._gradient = (dot, mix)
        dot, mix = self._gradient
        az, el = math.radians(world.azimuth_deg), math.radians(world.elevation_deg)
        dot.inputs[1].default_value = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                       math.sin(el))
        g = world.ground
        mix.inputs[6].default_value = (*(c * g for c in world.color), 1.0)  # A, colour
        mix.inputs[7].default_value = (*world.color, 1.0)  # B, colour
        nt.links.new(mix.outputs[2], bg.inputs["Color"])  # Result, colour
        bg.inputs["Strength"].default_value = world.strength
