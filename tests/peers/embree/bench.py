"""Embree vs kinetrace on closest-hit rays (driven by run.sh), two ray sets.

Mesh: icosphere with 6 subdivisions (81,920 triangles, radius 1), written as a .glb with
trimesh. Rays:
* incoherent: origins uniform on the sphere of radius 3, each aimed at a uniform point in the
  ball of radius 0.9 (so every ray hits, in a random direction), the distribution of
  shared/notes/raytracing.md §1h;
* camera: coherent primary rays of a pinhole camera 3 units from the centre looking at it, one
  ray through the centre of each pixel of a square image in scanline order, 40 degrees field of
  view (the sphere covers about 74 % of the pixels; the others miss).
Both tracers get identical float32 rays; only tracing is timed
(Embree's BVH is committed by an untimed first run, kinetrace times tracing itself).
Embree runs with its fastest flags (robust=False) and, for reference, robust=True. The
kinetrace and Embree hit counts and t sums are compared to catch a wrong tracer.
"""
import argparse
import json
import subprocess
import threading
import time

import numpy as np
import trimesh
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh


def make_inputs(work, n_rays):
    mesh = trimesh.creation.icosphere(subdivisions=6, radius=1.0)
    glb = f"{work}/icosphere6.glb"
    mesh.export(glb)
    rng = np.random.default_rng(12345)
    o = rng.normal(size=(n_rays, 3))
    o = 3.0 * o / np.linalg.norm(o, axis=1, keepdims=True)
    p = rng.normal(size=(n_rays, 3))
    p = p / np.linalg.norm(p, axis=1, keepdims=True) * 0.9 * rng.random((n_rays, 1)) ** (1 / 3)
    d = p - o
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.hstack([o, d]).astype("<f4")
    path = f"{work}/rays.bin"
    rays.tofile(path)
    return glb, path, mesh, rays


def camera_rays(work, n_rays):
    """Pinhole camera at (0, 0.3, 3) looking at the origin, y up, square image of about
    `n_rays` pixels, 40 degrees vertical field of view, scanline order."""
    side = int(round(np.sqrt(n_rays)))
    eye = np.array([0.0, 0.3, 3.0])
    fwd = -eye / np.linalg.norm(eye)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    half = np.tan(np.radians(40.0) / 2)
    c = (np.arange(side) + 0.5) / side * 2 - 1
    sx, sy = np.meshgrid(c * half, -c * half)
    d = fwd + sx[..., None] * right + sy[..., None] * up
    d = d.reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(eye, d.shape)
    rays = np.hstack([o, d]).astype("<f4")
    path = f"{work}/camera_rays.bin"
    rays.tofile(path)
    return path, rays


def kinetrace(bin_path, glb, rays_path, threads, repeats):
    best = None
    for _ in range(repeats):
        out = subprocess.run([bin_path, "bench", "rays", "--mesh", glb, "--rays", rays_path,
                              "--threads", str(threads)], check=True, capture_output=True, text=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        cpu = [json.loads(l) for l in out.stderr.splitlines() if l.startswith('{"cpu_seconds"')]
        r["cpu_seconds"] = cpu[-1]["cpu_seconds"] if cpu else float("nan")
        if best is None or r["seconds"] < best["seconds"]:
            best = r
    return best


def embree(mesh, rays, threads, repeats, robust):
    scene = rtcs.EmbreeScene(robust=robust)
    TriangleMesh(scene, np.ascontiguousarray(mesh.triangles, dtype=np.float32))
    o = np.ascontiguousarray(rays[:, :3], dtype=np.float32)
    d = np.ascontiguousarray(rays[:, 3:], dtype=np.float32)
    scene.run(o[:1024], d[:1024], query="DISTANCE")  # commits the BVH (untimed)
    parts = np.array_split(np.arange(len(o)), threads)
    results = [None] * threads

    def work(k):
        s = slice(parts[k][0], parts[k][-1] + 1)
        results[k] = scene.run(o[s], d[s], query="DISTANCE")

    best = None
    for _ in range(repeats):
        ths = [threading.Thread(target=work, args=(k,)) for k in range(threads)]
        c0 = time.process_time()
        t0 = time.perf_counter()
        for t in ths:
            t.start()
        for t in ths:
            t.join()
        secs = time.perf_counter() - t0
        cpu = time.process_time() - c0
        if best is None or secs < best[0]:
            best = (secs, np.concatenate(results), cpu)
    secs, t, cpu = best
    hit = t < 1e30
    return {"rays": len(o), "hits": int(hit.sum()), "sum_t": float(t[hit].astype(np.float64).sum()),
            "seconds": secs, "mrays_per_s": len(o) / secs / 1e6, "threads": threads, "cpu_seconds": cpu}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinetrace", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--rays", type=int, default=1 << 20)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    glb, rays_path, mesh, rays = make_inputs(a.work, a.rays)
    cam_path, cam = camera_rays(a.work, a.rays)
    print(f"mesh: icosphere(6), {len(mesh.faces)} triangles; {a.rays} incoherent rays, "
          f"{len(cam)} camera rays")
    ok = True
    for (kind, path, rs), threads in [(x, t) for x in (("incoherent", rays_path, rays), ("camera", cam_path, cam))
                                      for t in (1, 2)]:
        ok &= compare(kind, a, glb, mesh, path, rs, threads)
    raise SystemExit(0 if ok else 1)


def compare(kind, a, glb, mesh, rays_path, rays, threads):
    """Traces `rays` with both tracers on `threads` threads, prints rates and ratios; False
    when the two disagree on the hits."""
    ok = True
    k = kinetrace(a.kinetrace, glb, rays_path, threads, a.repeats)
    e = embree(mesh, rays, threads, a.repeats, robust=False)
    er = embree(mesh, rays, threads, a.repeats, robust=True)
    print(f"{kind} threads={threads}: kinetrace {k['mrays_per_s']:.2f} Mrays/s | "
          f"embree {e['mrays_per_s']:.2f} Mrays/s (robust: {er['mrays_per_s']:.2f}) | "
          f"ratio kinetrace/embree {k['mrays_per_s'] / e['mrays_per_s']:.3f} "
          f"(vs robust {k['mrays_per_s'] / er['mrays_per_s']:.3f})")
    kc, ec, erc = (len(rays) / x["cpu_seconds"] / 1e6 for x in (k, e, er))
    print(f"  per CPU second: kinetrace {kc:.2f} | embree {ec:.2f} (robust: {erc:.2f}) | "
          f"ratio {kc / ec:.3f} (vs robust {kc / erc:.3f})")
    print(f"  kinetrace {json.dumps(k)}")
    print(f"  embree    hits {e['hits']} sum_t {e['sum_t']:.3f}")
    if k["triangles"] != len(mesh.faces):
        print(f"  MISMATCH: kinetrace traced {k['triangles']} triangles")
        ok = False
    if abs(k["hits"] - e["hits"]) > 1e-4 * len(rays) or abs(k["sum_t"] - e["sum_t"]) > 1e-5 * e["sum_t"]:
        print("  MISMATCH between kinetrace and embree hits / sum_t")
        ok = False
    return ok


if __name__ == "__main__":
    main()
