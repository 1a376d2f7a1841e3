"""The reference scene of the peer comparisons, described once and built for every renderer
(kinetrace, Mitsuba 3, Blender Cycles): a diffuse sphere on a ground plane under one rect
light, seen by a perspective camera, black environment.

Conventions: y-up, linear RGB radiance, box pixel filter, `max_depth` in Mitsuba's meaning
(path segments: 2 = direct light only). Each renderer's builder converts from these.
"""
import trimesh

SCENE = {
    "width": 256, "height": 256, "max_depth": 4,
    "camera": {"from": [0.0, 0.5, 4.0], "to": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov_y_deg": 40.0},
    "sphere": {"center": [0.0, 0.0, 0.0], "radius": 1.0, "subdivisions": 5, "albedo": [0.8, 0.8, 0.8]},
    "ground": {"height": -1.0, "albedo": [0.5, 0.5, 0.5], "half_size": 200.0},
    # The points center + s u + t v, s, t in [-1/2, 1/2], emitting toward u x v (= -y here).
    "light": {"center": [0.0, 3.0, 0.0], "u": [1.0, 0.0, 0.0], "v": [0.0, 0.0, 1.0], "radiance": [20.0, 20.0, 20.0]},
}


def sphere_mesh():
    """The sphere as a triangle mesh (trimesh icosphere), shared by every renderer."""
    s = SCENE["sphere"]
    m = trimesh.creation.icosphere(subdivisions=s["subdivisions"], radius=s["radius"])
    m.apply_translation(s["center"])
    return m
