"""kinetrace vs Mitsuba 3's `envmap` emitter: the same equirectangular EXR (written here),
intensity and rotation about +y, lighting a diffuse sphere seen by a perspective camera, no
other light (run.sh drives it).

kinetrace documents its map convention as Mitsuba 3's (raytracer/src/envmap.rs): y up, u =
atan2(x, -z) / 2 pi, v = acos(y) / pi, `rotation_deg` = Mitsuba's `to_world` rotate about
+y. The map has distinct colours in every direction, so a mirrored, shifted or wrongly
rotated lookup shows up as a large error both in the sky the camera sees directly and on the
sphere. Mitsuba interpolates texels bilinearly and kinetrace takes the nearest texel; the map
is smooth (features many texels wide) so that difference stays well below the thresholds.

Checks (exit 1 on failure):
  * sky pixels (camera rays that escape): median relative difference < 3 %;
  * sphere pixels at high spp: mean radiance within 2 % and relative RMSE < 5 %;
  * a deliberately wrong rotation (+90 degrees) must fail the sky check (the test's power).
"""
import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time

import numpy as np
import OpenEXR
import trimesh

# The Mitsuba peer's module (its variant loading), loaded by path: both files are compare.py.
_spec = importlib.util.spec_from_file_location(
    "mitsuba_peer", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "mitsuba", "compare.py"))
mts_peer = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mts_peer)

W, H, MAX_DEPTH = 160, 120, 3
CAMERA = {"from": [0.0, 0.4, 4.0], "to": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov_y_deg": 50.0}
ALBEDO = [0.8, 0.8, 0.8]
ROTATION_DEG, INTENSITY = 30.0, 1.5


def make_map(path, w=256, h=128):
    """A smooth sky: blue gradient above, brown below, a red lobe toward map +x (u = 1/4), a
    green one toward -x (u = 3/4), a bright warm sun at u = 0.4, 35 degrees up."""
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    uu, vv = np.meshgrid(u, v)
    phi, theta = 2 * np.pi * uu, np.pi * vv
    d = np.stack([np.sin(phi) * np.sin(theta), np.cos(theta), -np.cos(phi) * np.sin(theta)], axis=-1)
    up = np.clip(d[..., 1], 0, 1)[..., None]
    img = np.where(d[..., 1:2] > 0, (1 - up) * [0.5, 0.6, 0.8] + up * [0.15, 0.3, 0.9], [0.25, 0.18, 0.1])

    def lobe(direction, sharpness):
        c = np.asarray(direction, dtype=np.float64)
        c /= np.linalg.norm(c)
        return np.exp(sharpness * ((d @ c) - 1.0))[..., None]

    img = img + 1.5 * lobe([1, 0.2, 0], 4) * [1, 0, 0] + 1.5 * lobe([-1, 0.2, 0], 4) * [0, 1, 0]
    el, az = np.radians(35), 2 * np.pi * 0.4
    sun = [np.sin(az) * np.cos(el), np.sin(el), -np.cos(az) * np.cos(el)]
    img = img + 60.0 * lobe(sun, 400) * [1.0, 0.9, 0.7]
    img = np.ascontiguousarray(img.astype(np.float32))
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGB": img}) as f:
        f.write(path)


def sphere_mesh():
    return trimesh.creation.icosphere(subdivisions=5, radius=1.0)


def render_kinetrace(bin_path, work, spp, threads, rotation):
    m = sphere_mesh()
    m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[*ALBEDO, 1.0], metallicFactor=0.0, roughnessFactor=1.0))
    glb = os.path.join(work, "sphere.glb")
    m.export(glb, include_normals=True)
    name = f"env{spp}_{int(rotation)}"
    job = {
        "version": 1, "name": name, "rig": {"path": glb}, "clip": {"kind": "rest"}, "frames": "0",
        "render": {
            "width": W, "height": H, "spp": spp, "max_depth": MAX_DEPTH, "seed": 1,
            "camera": {"type": "look_at", **CAMERA}, "lights": [], "ground": None,
            # Lambertian like Mitsuba's `diffuse` (the glTF material would add a GGX layer).
            "materials": [{"type": "diffuse", "albedo": ALBEDO}],
            "environment": {"type": "map", "path": "sky.exr", "intensity": INTENSITY, "rotation_deg": rotation},
        },
        "checks": {"joint_limits": False, "max_volume_change": None},
        "output": {"dir": os.path.join(work, name), "pixel": "float", "png": False},
    }
    path = os.path.join(work, f"{name}.json")
    with open(path, "w") as f:
        json.dump(job, f)
    t0 = time.perf_counter()
    # --force: render again although a previous run's verified frames are there.
    subprocess.run([bin_path, "render", path, "--threads", str(threads), "--force"], check=True, capture_output=True)
    wall = time.perf_counter() - t0
    with open(os.path.join(job["output"]["dir"], f"{name}.report.json")) as f:
        tm = json.load(f)["frames"][0]["timings_ms"]
    with OpenEXR.File(os.path.join(job["output"]["dir"], f"{name}.0000.exr"), separate_channels=True) as f:
        ch = f.channels()
        img = np.stack([np.asarray(ch[k].pixels, dtype=np.float32) for k in "RGB"], axis=-1)
        alpha = np.asarray(ch["A"].pixels, dtype=np.float32)
    return img, alpha, tm["render"] / 1e3, wall


def render_mitsuba(mi, work, spp, seed):
    import drjit as dr
    T = mi.ScalarTransform4f
    sm = sphere_mesh()
    props = mi.Properties()
    props["bsdf"] = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": ALBEDO}})
    mesh = mi.Mesh("sphere", vertex_count=len(sm.vertices), face_count=len(sm.faces), has_vertex_normals=True,
                   props=props)
    p = mi.traverse(mesh)
    scalar = mi.variant().startswith("scalar")
    arr_f = (lambda a: dr.scalar.ArrayXf(a)) if scalar else mi.Float
    arr_u = (lambda a: dr.scalar.ArrayXu(a)) if scalar else mi.UInt32
    p["vertex_positions"] = arr_f(np.asarray(sm.vertices, dtype=np.float32).ravel())
    p["faces"] = arr_u(np.asarray(sm.faces, dtype=np.uint32).ravel())
    p["vertex_normals"] = arr_f(np.asarray(sm.vertex_normals, dtype=np.float32).ravel())
    p.update()
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": MAX_DEPTH},
        "sensor": {"type": "perspective", "fov": CAMERA["fov_y_deg"], "fov_axis": "y",
                   "to_world": T().look_at(origin=CAMERA["from"], target=CAMERA["to"], up=CAMERA["up"]),
                   "sampler": {"type": "independent", "sample_count": spp},
                   "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"},
                            "pixel_format": "rgb", "component_format": "float32"}},
        "sphere": mesh,
        "sky": {"type": "envmap", "filename": os.path.join(work, "sky.exr"), "scale": INTENSITY,
                "to_world": T().rotate([0, 1, 0], ROTATION_DEG)},
    })
    t0 = time.perf_counter()
    img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)[..., :3]
    return np.ascontiguousarray(img), time.perf_counter() - t0


def sky_error(kt, alpha, ref):
    sky = alpha == 0
    rel = np.abs(kt[sky] - ref[sky]).sum(-1) / np.maximum(ref[sky].sum(-1), 1e-6)
    return float(np.median(rel)), int(sky.sum())


def sphere_errors(kt, alpha, ref):
    s = alpha == 1
    mean_rel = abs(float(kt[s].mean()) - float(ref[s].mean())) / float(ref[s].mean())
    rmse = float(np.sqrt(((kt[s] - ref[s]) ** 2).mean())) / float(ref[s].mean())
    return mean_rel, rmse


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinetrace", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variant", default="scalar_rgb")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    make_map(os.path.join(a.work, "sky.exr"))
    mi = mts_peer.load_mitsuba(a.variant, a.threads)
    print(f"envmap scene: {W}x{H}, max_depth {MAX_DEPTH}")
    ref, ref_secs = render_mitsuba(mi, a.work, a.ref_spp, seed=0)
    mts, mts_secs = render_mitsuba(mi, a.work, a.spp, seed=1)
    kt_ref, alpha, _, _ = render_kinetrace(a.kinetrace, a.work, a.ref_spp, a.threads, ROTATION_DEG)
    kt, _, kt_secs, kt_wall = render_kinetrace(a.kinetrace, a.work, a.spp, a.threads, ROTATION_DEG)
    wrong, wrong_alpha, _, _ = render_kinetrace(a.kinetrace, a.work, a.spp, a.threads, ROTATION_DEG + 90)
    sky, n_sky = sky_error(kt, alpha, ref)
    sky_wrong, _ = sky_error(wrong, wrong_alpha, ref)
    mean_rel, rmse_hi = sphere_errors(kt_ref, alpha, ref)
    _, rmse_kt = sphere_errors(kt, alpha, ref)
    _, rmse_mts = sphere_errors(mts, alpha, ref)
    print(f"reference: mitsuba {a.ref_spp} spp in {ref_secs:.1f} s")
    print(f"sky ({n_sky} px): median relative difference {sky:.4f} (rotation off by 90 degrees: {sky_wrong:.4f})")
    print(f"sphere, kinetrace {a.ref_spp} spp vs reference: mean {mean_rel:.4f}, relative RMSE {rmse_hi:.4f}")
    print(f"sphere relative RMSE at {a.spp} spp: kinetrace {rmse_kt:.4f} ({kt_secs:.3f} s render, "
          f"{kt_wall:.2f} s process), mitsuba {rmse_mts:.4f} ({mts_secs:.3f} s)")
    ok = sky < 0.03 and sky_wrong > 0.1 and mean_rel < 0.02 and rmse_hi < 0.05
    print("PASS" if ok else "FAIL")
    sys.stdout.flush()
    os._exit(0 if ok else 1)  # mitsuba 3.9.1 / drjit 1.5.0 can hang in interpreter shutdown


if __name__ == "__main__":
    main()
