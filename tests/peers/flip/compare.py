"""Renders frame pairs with kinetrace, runs `kinetrace diff` (its own FLIP) and NVIDIA's
flip-evaluator on the same two images, and prints both means."""
import argparse, json, os, subprocess, sys

import flip_evaluator as flip


def render(kt, job, out, frames, seed=None, root=None):
    if seed is not None:
        spec = json.load(open(job))
        spec["render"]["seed"] = seed
        spec["rig"]["path"] = os.path.join(os.path.dirname(job), spec["rig"]["path"])
        if "path" in spec["clip"]:
            spec["clip"]["path"] = os.path.join(os.path.dirname(job), spec["clip"]["path"])
        job = os.path.join(out, "job.json")
        os.makedirs(out, exist_ok=True)
        json.dump(spec, open(job, "w"))
    subprocess.run([kt, "render", job, "--out", out, "--frames", frames], check=True, capture_output=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinetrace", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--tol", type=float, default=0.005)
    a = ap.parse_args()
    job = os.path.join(a.root, "golden/leg_keyframes/job.json")
    w = a.work
    render(a.kinetrace, job, os.path.join(w, "s5"), "1,9")
    render(a.kinetrace, job, os.path.join(w, "s6"), "1", seed=6)
    f = lambda d, n: os.path.join(w, d, "leg_keyframes.%04d.exr" % n)
    pairs = [("pose 1 vs pose 9", f("s5", 1), f("s5", 9)),
             ("seed 5 vs seed 6", f("s5", 1), f("s6", 1)),
             ("identical", f("s5", 1), f("s5", 1))]
    worst = 0.0
    for name, x, y in pairs:
        out = os.path.join(w, name.replace(" ", "_"))
        r = subprocess.run([a.kinetrace, "diff", x, y, "--tolerant", "--out", out], capture_output=True, text=True)
        ours = json.loads(r.stdout).get("flip_mean", 0.0)
        _, theirs, _ = flip.evaluate(os.path.join(out, "a.png"), os.path.join(out, "b.png"), "LDR")
        d = abs(ours - theirs)
        worst = max(worst, d)
        print(f"{name:18s} kinetrace FLIP {ours:.5f}   flip-evaluator {theirs:.5f}   |diff| {d:.5f}")
    print(f"largest difference {worst:.5f} (tolerance {a.tol})")
    sys.exit(0 if worst <= a.tol else 1)


if __name__ == "__main__":
    main()
