"""Renders the reference scene (../reference_scene.py) with Blender Cycles through PyPI `bpy`
and saves the linear RGB image as .npy plus the render time as JSON. Run by run.sh inside
the Cycles venv (bpy wheels pin their own CPython minor version: bpy 4.x is cp311).

Conversions from the scene's conventions:
* Blender is z-up: a y-up point (x, y, z) becomes (x, -z, y).
* `max_depth` counts path segments (2 = direct light); Cycles counts bounces after the first
  hit (0 = direct light), so max_bounces = max_depth - 2.
* The rect light is an emissive quad with an Emission shader of strength 1 and colour =
  radiance (Cycles' emission strength is radiance for mesh lights), emitting from its front
  only (emission sampling FRONT), like kinetrace's one-sided rect and Mitsuba's area emitter.
* Box pixel filter of width 1, no adaptive sampling, no denoising, no clamping, Standard view
  transform and float EXR output, so the pixels are the estimator's linear radiance.
"""
import argparse
import json
import math
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix, Vector

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from reference_scene import SCENE, sphere_mesh  # noqa: E402


def zup(p):
    x, y, z = p
    return (x, -z, y)


def diffuse_material(name, albedo):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (*albedo, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0  # Lambertian
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def emission_material(name, radiance):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    em = nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*radiance, 1.0)
    em.inputs["Strength"].default_value = 1.0
    mat.node_tree.links.new(em.outputs["Emission"], out.inputs["Surface"])
    mat.cycles.emission_sampling = "FRONT"
    return mat


def mesh_object(name, verts, faces, material, smooth=False):
    me = bpy.data.meshes.new(name)
    me.from_pydata([zup(v) for v in verts], [], [list(map(int, f)) for f in faces])
    me.update()
    for poly in me.polygons:
        poly.use_smooth = smooth
    me.materials.append(material)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def build(spp, seed, threads):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device = "CPU"
    cy.samples = spp
    cy.seed = seed
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.max_bounces = SCENE["max_depth"] - 2
    cy.diffuse_bounces = SCENE["max_depth"] - 2
    cy.glossy_bounces = cy.transmission_bounces = cy.volume_bounces = cy.transparent_max_bounces = 0
    cy.sample_clamp_direct = 0.0
    cy.sample_clamp_indirect = 0.0
    cy.caustics_reflective = cy.caustics_refractive = False
    cy.blur_glossy = 0.0
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 1.0
    scene.render.threads_mode = "FIXED"
    scene.render.threads = threads
    scene.render.resolution_x = SCENE["width"]
    scene.render.resolution_y = SCENE["height"]
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0

    world = bpy.data.worlds.new("black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world

    s, g, l, c = SCENE["sphere"], SCENE["ground"], SCENE["light"], SCENE["camera"]
    sm = sphere_mesh()
    mesh_object("sphere", sm.vertices.tolist(), sm.faces.tolist(), diffuse_material("sphere", s["albedo"]), smooth=True)
    h, y = g["half_size"], g["height"]
    mesh_object("ground", [[-h, y, -h], [h, y, -h], [h, y, h], [-h, y, h]], [[0, 2, 1], [0, 3, 2]],
                diffuse_material("ground", g["albedo"]))
    C, U, W = (np.array(l[k], dtype=np.float64) for k in ("center", "u", "v"))
    quad = [C - U / 2 - W / 2, C + U / 2 - W / 2, C + U / 2 + W / 2, C - U / 2 + W / 2]
    # Winding (0, 1, 2, 3) has normal U x W, the emitting side (Blender: counter-clockwise front).
    mesh_object("light", [q.tolist() for q in quad], [[0, 1, 2, 3]], emission_material("light", l["radiance"]))

    cam_data = bpy.data.cameras.new("camera")
    cam_data.sensor_fit = "VERTICAL"
    cam_data.angle_y = math.radians(c["fov_y_deg"])
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    eye, target, up = (Vector(zup(c[k])) for k in ("from", "to", "up"))
    forward = (target - eye).normalized()
    right = forward.cross(up).normalized()
    true_up = right.cross(forward)
    # Blender cameras look along local -Z with local +Y up.
    rot = Matrix((right, true_up, -forward)).transposed()
    cam.matrix_world = Matrix.Translation(eye) @ rot.to_4x4()
    scene.camera = cam
    return scene


def render(spp, seed, threads, out_npy, repeats):
    """Renders at `spp` `repeats` times (same seed, same image); returns the best time."""
    scene = build(spp, seed, threads)
    path = out_npy.replace(".npy", ".exr")
    scene.render.filepath = path
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.image_settings.color_mode = "RGB"
    secs = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=False)
        t = time.perf_counter() - t0
        secs = t if secs is None else min(secs, t)
    bpy.data.images["Render Result"].save_render(path)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], dtype=np.float32).reshape(SCENE["height"], SCENE["width"], img.channels)
    # Blender's pixel buffer starts at the bottom row.
    np.save(out_npy, np.ascontiguousarray(px[::-1, :, :3]))
    return secs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, nargs="+", required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--work", required=True)
    ap.add_argument("--repeats", type=int, default=3, help="best of N timings for the first --spp value")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    times = {}
    for k, spp in enumerate(a.spp):
        out = os.path.join(a.work, f"cycles_{spp}.npy")
        times[spp] = render(spp, a.seed, a.threads, out, a.repeats if k == 0 else 1)
        print(f"cycles {bpy.app.version_string}: {spp} spp in {times[spp]:.3f} s -> {out}", flush=True)
    with open(os.path.join(a.work, "cycles_times.json"), "w") as f:
        json.dump({"version": bpy.app.version_string, "threads": a.threads, "seconds": times}, f)


if __name__ == "__main__":
    main()
