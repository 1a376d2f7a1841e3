"""kinetrace vs Mitsuba 3: correctness (FLIP against a high-spp reference) and equal-quality
time, on one scene described once in SCENE and built for both renderers (driven by run.sh).

Conventions shared by both: y-up, radiance in linear RGB, box pixel filter, `max_depth` in
Mitsuba's meaning (path segments; kinetrace uses the same), black environment. The ground is
kinetrace's analytic infinite plane and, for Mitsuba, a 400 x 400 square (its far part gets
almost no light from a 1 m^2 lamp 4 m above, so the difference is below the noise).
"""
import argparse
import hashlib
import json
import os
import subprocess
import sys
import time

import numpy as np
import OpenEXR
import flip_evaluator as flip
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
    s = SCENE["sphere"]
    m = trimesh.creation.icosphere(subdivisions=s["subdivisions"], radius=s["radius"])
    m.apply_translation(s["center"])
    return m


def write_kinetrace_job(work, spp):
    m = sphere_mesh()
    m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[*SCENE["sphere"]["albedo"], 1.0], metallicFactor=0.0, roughnessFactor=1.0))
    glb = os.path.join(work, "sphere.glb")
    m.export(glb, include_normals=True)
    c, l, g = SCENE["camera"], SCENE["light"], SCENE["ground"]
    job = {
        "version": 1, "name": f"mts{spp}", "rig": {"path": glb}, "clip": {"kind": "rest"}, "frames": "0",
        "render": {
            "width": SCENE["width"], "height": SCENE["height"], "spp": spp, "max_depth": SCENE["max_depth"], "seed": 1,
            "camera": {"type": "look_at", "from": c["from"], "to": c["to"], "up": c["up"], "fov_y_deg": c["fov_y_deg"]},
            "lights": [{"type": "rect", "center": l["center"], "u": l["u"], "v": l["v"], "radiance": l["radiance"]}],
            "ground": {"height": g["height"], "albedo": g["albedo"]},
            "environment": [0.0, 0.0, 0.0],
        },
        "checks": {"joint_limits": False, "max_volume_change": None},
        "output": {"dir": os.path.join(work, f"kt{spp}"), "pixel": "float", "compression": "zip", "png": True},
    }
    path = os.path.join(work, f"job{spp}.json")
    with open(path, "w") as f:
        json.dump(job, f)
    return path, job


def render_kinetrace(bin_path, work, spp, threads):
    path, job = write_kinetrace_job(work, spp)
    t0 = time.perf_counter()
    subprocess.run([bin_path, "render", path, "--threads", str(threads)], check=True, capture_output=True)
    wall = time.perf_counter() - t0
    out = job["output"]["dir"]
    with open(os.path.join(out, "report.json")) as f:
        rep = json.load(f)
    tm = rep["frames"][0]["timings_ms"]
    with OpenEXR.File(os.path.join(out, f"{job['name']}.0000.exr"), separate_channels=True) as f:
        ch = f.channels()
        img = np.stack([np.asarray(ch[k].pixels, dtype=np.float32) for k in "RGB"], axis=-1)
    # Render time: BVH build + path tracing (the same work Mitsuba's render call does, whose
    # BVH is built when the scene loads; both exclude file loading and writing).
    return img, (tm["bvh"] + tm["render"]) / 1e3, wall


def mitsuba_scene(mi, spp):
    import drjit as dr
    T = mi.ScalarTransform4f

    def mesh(name, V, F, N=None, bsdf=None, emitter=None):
        props = mi.Properties()
        if bsdf:
            props["bsdf"] = mi.load_dict(bsdf)
        if emitter:
            props["emitter"] = mi.load_dict(emitter)
        m = mi.Mesh(name, vertex_count=len(V), face_count=len(F), has_vertex_normals=N is not None, props=props)
        p = mi.traverse(m)
        scalar = mi.variant().startswith("scalar")
        arr_f = (lambda a: dr.scalar.ArrayXf(a)) if scalar else mi.Float
        arr_u = (lambda a: dr.scalar.ArrayXu(a)) if scalar else mi.UInt32
        p["vertex_positions"] = arr_f(np.asarray(V, dtype=np.float32).ravel())
        p["faces"] = arr_u(np.asarray(F, dtype=np.uint32).ravel())
        if N is not None:
            p["vertex_normals"] = arr_f(np.asarray(N, dtype=np.float32).ravel())
        p.update()
        return m

    def rgb(v):
        return {"type": "rgb", "value": list(v)}

    s, g, l, c = SCENE["sphere"], SCENE["ground"], SCENE["light"], SCENE["camera"]
    sm = sphere_mesh()
    h, y = g["half_size"], g["height"]
    Vg = [[-h, y, -h], [h, y, -h], [h, y, h], [-h, y, h]]
    Fg = [[0, 2, 1], [0, 3, 2]]  # normal +y (Mitsuba's diffuse BSDF is one-sided)
    C, U, W = (np.array(l[k], dtype=np.float64) for k in ("center", "u", "v"))
    Vl = [C - U / 2 - W / 2, C + U / 2 - W / 2, C + U / 2 + W / 2, C - U / 2 + W / 2]
    Fl = [[0, 1, 2], [0, 2, 3]]  # normal (U x W): the emitting side
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": SCENE["max_depth"]},
        "sensor": {"type": "perspective", "fov": c["fov_y_deg"], "fov_axis": "y",
                   "to_world": T().look_at(origin=c["from"], target=c["to"], up=c["up"]),
                   "sampler": {"type": "independent", "sample_count": spp},
                   "film": {"type": "hdrfilm", "width": SCENE["width"], "height": SCENE["height"],
                            "rfilter": {"type": "box"}, "pixel_format": "rgb", "component_format": "float32"}},
        "sphere": mesh("sphere", sm.vertices, sm.faces, sm.vertex_normals,
                       bsdf={"type": "diffuse", "reflectance": rgb(s["albedo"])}),
        "ground": mesh("ground", Vg, Fg, bsdf={"type": "diffuse", "reflectance": rgb(g["albedo"])}),
        "light": mesh("light", Vl, Fl, emitter={"type": "area", "radiance": rgb(l["radiance"])}),
    })


def render_mitsuba(mi, spp, seed):
    scene = mitsuba_scene(mi, spp)
    mi.render(scene, spp=1, seed=seed + 1000)  # JIT compile / warm up (untimed)
    t0 = time.perf_counter()
    img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)
    return np.ascontiguousarray(img[..., :3]), time.perf_counter() - t0


def mean_flip(ref, test):
    # FLIP's binding reads the buffers as dense HxWx3 float32 arrays.
    a, b = (np.ascontiguousarray(np.maximum(x, 0), dtype=np.float32) for x in (ref, test))
    return float(flip.evaluate(a, b, "HDR", applyMagma=False)[1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinetrace", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variant", default="auto")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)

    import mitsuba as mi
    import drjit as dr
    variants = ["llvm_ad_rgb", "scalar_rgb"] if a.variant == "auto" else [a.variant]
    for v in variants:
        try:
            mi.set_variant(v)
            break
        except Exception as e:  # llvm variants need a system libLLVM
            print(f"mitsuba variant {v} unavailable: {e}")
    dr.set_thread_count(a.threads)
    print(f"mitsuba {mi.__version__} variant {mi.variant()}, {a.threads} threads; scene "
          f"{SCENE['width']}x{SCENE['height']}, max_depth {SCENE['max_depth']}")

    scene_hash = hashlib.sha1(json.dumps(SCENE, sort_keys=True).encode()).hexdigest()[:12]
    ref_path = os.path.join(a.work, f"ref_{mi.variant()}_{a.ref_spp}_{scene_hash}.npy")
    if os.path.exists(ref_path):
        ref = np.load(ref_path)
        print(f"reference: {ref_path} (cached)")
    else:
        ref, secs = render_mitsuba(mi, a.ref_spp, seed=0)
        np.save(ref_path, ref)
        print(f"reference: mitsuba {a.ref_spp} spp in {secs:.1f} s")

    if not ref.mean() > 1e-3:
        raise SystemExit(f"reference image is black (mean {ref.mean()}): scene built wrong")
    mts, mts_secs = render_mitsuba(mi, a.spp, seed=1)
    mts_flip = mean_flip(ref, mts)
    kt, kt_secs, kt_wall = render_kinetrace(a.kinetrace, a.work, a.spp, a.threads)
    kt_flip = mean_flip(ref, kt)
    print(f"image mean: reference {ref.mean():.5f}, mitsuba@{a.spp} {mts.mean():.5f}, kinetrace@{a.spp} {kt.mean():.5f}")
    print(f"mean FLIP vs reference at {a.spp} spp: kinetrace {kt_flip:.5f}, mitsuba {mts_flip:.5f} "
          f"-> {'PASS' if kt_flip <= mts_flip else 'FAIL'}")
    print(f"time at {a.spp} spp: kinetrace {kt_secs:.3f} s (process {kt_wall:.2f} s), mitsuba {mts_secs:.3f} s")

    # Equal quality: the fewest spp (powers of two) at which kinetrace's FLIP is no larger.
    eq = None
    spp = 1
    while spp <= a.spp:
        img, secs, _ = (kt, kt_secs, kt_wall) if spp == a.spp else render_kinetrace(a.kinetrace, a.work, spp, a.threads)
        f = mean_flip(ref, img)
        print(f"  kinetrace {spp:4d} spp: FLIP {f:.5f}, {secs:.3f} s")
        if f <= mts_flip:
            eq = (spp, secs, f)
            break
        spp *= 2
    if eq:
        print(f"equal quality (mitsuba {a.spp} spp, FLIP {mts_flip:.5f}): kinetrace {eq[0]} spp in {eq[1]:.3f} s "
              f"vs mitsuba {mts_secs:.3f} s -> kinetrace/mitsuba time {eq[1] / mts_secs:.2f}")
    else:
        print(f"equal quality: kinetrace did not reach FLIP {mts_flip:.5f} within {a.spp} spp")
    print("cycles: not run (PyPI bpy ships only CPython 3.13 wheels; this machine has 3.11)")
    sys.stdout.flush()
    # os._exit: mitsuba 3.9.1 / drjit 1.5.0 can hang in interpreter shutdown (notes §4b).
    os._exit(0 if kt_flip <= mts_flip else 1)


if __name__ == "__main__":
    main()
