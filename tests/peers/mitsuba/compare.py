"""kinetrace vs Mitsuba 3: correctness (FLIP against a high-spp reference) and equal-quality
time, on the scene described once in ../reference_scene.py and built here for both renderers
(driven by run.sh; ../cycles builds the same scene for Blender Cycles).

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

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from reference_scene import SCENE, sphere_mesh  # noqa: E402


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
            # The same Lambertian BSDF as Mitsuba's `diffuse` (the glTF material alone would
            # be metallic-roughness with roughness 1, which keeps a GGX layer).
            "materials": [{"type": "diffuse", "albedo": SCENE["sphere"]["albedo"]}],
        },
        "checks": {"joint_limits": False, "max_volume_change": None},
        "output": {"dir": os.path.join(work, f"kt{spp}"), "pixel": "float", "compression": "zip", "png": True},
    }
    path = os.path.join(work, f"job{spp}.json")
    with open(path, "w") as f:
        json.dump(job, f)
    return path, job


def render_kinetrace(bin_path, work, spp, threads, repeats=None):
    """Renders the scene at `spp`; returns the image, the best render time of `repeats` runs
    (env REPEATS, default 3: the machines are shared, the fastest run is the least disturbed
    one; the image is the same every run) and the process wall time of that run."""
    repeats = repeats or int(os.environ.get("REPEATS", "3"))
    path, job = write_kinetrace_job(work, spp)
    out = job["output"]["dir"]
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        # --force: render again although the outputs of the previous run are there.
        subprocess.run([bin_path, "render", path, "--threads", str(threads), "--force"], check=True,
                       capture_output=True)
        wall = time.perf_counter() - t0
        with open(os.path.join(out, f"{job['name']}.report.json")) as f:
            tm = json.load(f)["frames"][0]["timings_ms"]
        secs = (tm["bvh"] + tm["render"]) / 1e3
        if best is None or secs < best[0]:
            best = (secs, wall)
    with OpenEXR.File(os.path.join(out, f"{job['name']}.0000.exr"), separate_channels=True) as f:
        ch = f.channels()
        img = np.stack([np.asarray(ch[k].pixels, dtype=np.float32) for k in "RGB"], axis=-1)
    # Render time: BVH build + path tracing (the same work Mitsuba's render call does, whose
    # BVH is built when the scene loads; both exclude file loading and writing).
    return img, best[0], best[1]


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


def render_mitsuba(mi, spp, seed, repeats=1, timed=True):
    """The image at `spp` and the best warm render time of `repeats` runs. With `timed`, an
    untimed render at the same `spp` (another seed) first compiles and caches the kernels,
    so the timed renders measure rendering only (Dr.Jit's LLVM backend traces the Python
    loop and JIT-compiles it on the first call, which takes longer than the 64-spp render
    itself); without it (the reference) a 1-spp render warms up."""
    scene = mitsuba_scene(mi, spp)
    mi.render(scene, spp=spp if timed else 1, seed=seed + 1000)  # JIT compile / warm up (untimed)
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)
        secs = time.perf_counter() - t0
        best = secs if best is None else min(best, secs)
    return np.ascontiguousarray(img[..., :3]), best


def spp_ladder(top):
    """1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 13, 16, 19, 23, 27, 32, ... up to `top`: sample counts
    a factor 2^(1/4) apart, so the equal-quality time is bracketed within about 19 %."""
    out, k = [], 0
    while True:
        s = int(round(2 ** (k / 4)))
        if s > top:
            return out
        if not out or s != out[-1]:
            out.append(s)
        k += 1


def mean_flip(ref, test):
    # FLIP's binding reads the buffers as dense HxWx3 float32 arrays.
    a, b = (np.ascontiguousarray(np.maximum(x, 0), dtype=np.float32) for x in (ref, test))
    return float(flip.evaluate(a, b, "HDR", applyMagma=False)[1])


def load_mitsuba(variant, threads):
    """Imports Mitsuba with `variant` ("auto": the LLVM one if it loads, else scalar)."""
    import mitsuba as mi
    import drjit as dr
    variants = ["llvm_ad_rgb", "scalar_rgb"] if variant == "auto" else [variant]
    for v in variants:
        try:
            mi.set_variant(v)
            break
        except Exception as e:  # llvm variants need a system libLLVM (run.sh installs one)
            print(f"mitsuba variant {v} unavailable: {e}")
            if variant != "auto":
                raise SystemExit(f"mitsuba variant {v} asked for but unavailable "
                                 f"(DRJIT_LIBLLVM_PATH={os.environ.get('DRJIT_LIBLLVM_PATH')})")
    dr.set_thread_count(threads)
    print(f"mitsuba {mi.__version__} variant {mi.variant()}, {threads} threads; scene "
          f"{SCENE['width']}x{SCENE['height']}, max_depth {SCENE['max_depth']}")
    return mi


def reference(work, ref_spp, threads, variant, mi=None):
    """The high-spp Mitsuba image of the scene, cached in `work` by scene hash."""
    os.makedirs(work, exist_ok=True)
    mi = mi or load_mitsuba(variant, threads)
    scene_hash = hashlib.sha1(json.dumps(SCENE, sort_keys=True).encode()).hexdigest()[:12]
    ref_path = os.path.join(work, f"ref_{mi.variant()}_{ref_spp}_{scene_hash}.npy")
    if os.path.exists(ref_path):
        print(f"reference: {ref_path} (cached)")
        return np.load(ref_path)
    ref, secs = render_mitsuba(mi, ref_spp, seed=0, timed=False)
    np.save(ref_path, ref)
    print(f"reference: mitsuba {ref_spp} spp in {secs:.1f} s")
    return ref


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

    mi = load_mitsuba(a.variant, a.threads)
    ref = reference(a.work, a.ref_spp, a.threads, a.variant, mi)
    if not ref.mean() > 1e-3:
        raise SystemExit(f"reference image is black (mean {ref.mean()}): scene built wrong")
    mts, mts_secs = render_mitsuba(mi, a.spp, seed=1, repeats=int(os.environ.get("REPEATS", "3")))
    mts_flip = mean_flip(ref, mts)
    kt, kt_secs, kt_wall = render_kinetrace(a.kinetrace, a.work, a.spp, a.threads)
    kt_flip = mean_flip(ref, kt)
    print(f"image mean: reference {ref.mean():.5f}, mitsuba@{a.spp} {mts.mean():.5f}, kinetrace@{a.spp} {kt.mean():.5f}")
    print(f"mean FLIP vs reference at {a.spp} spp: kinetrace {kt_flip:.5f}, mitsuba {mts_flip:.5f} "
          f"-> {'PASS' if kt_flip <= mts_flip else 'FAIL'}")
    print(f"time at {a.spp} spp: kinetrace {kt_secs:.3f} s (process {kt_wall:.2f} s), mitsuba {mts_secs:.3f} s")

    # Equal quality: the fewest spp (on a ladder of ratio 2^(1/4)) at which kinetrace's FLIP is no larger.
    eq = None
    for spp in spp_ladder(a.spp):
        img, secs, _ = (kt, kt_secs, kt_wall) if spp == a.spp else render_kinetrace(a.kinetrace, a.work, spp, a.threads)
        f = mean_flip(ref, img)
        print(f"  kinetrace {spp:4d} spp: FLIP {f:.5f}, {secs:.3f} s")
        if f <= mts_flip:
            eq = (spp, secs, f)
            break
    if eq:
        print(f"equal quality (mitsuba {a.spp} spp, FLIP {mts_flip:.5f}): kinetrace {eq[0]} spp in {eq[1]:.3f} s "
              f"vs mitsuba {mts_secs:.3f} s -> kinetrace/mitsuba time {eq[1] / mts_secs:.2f}")
    else:
        print(f"equal quality: kinetrace did not reach FLIP {mts_flip:.5f} within {a.spp} spp")
    print("cycles: see ../cycles/run.sh")
    sys.stdout.flush()
    # os._exit: mitsuba 3.9.1 / drjit 1.5.0 can hang in interpreter shutdown (notes §4b).
    os._exit(0 if kt_flip <= mts_flip else 1)


if __name__ == "__main__":
    main()
