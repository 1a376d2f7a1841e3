"""Compares kinetrace's deformation measurements with independent implementations.

* Volume: trimesh's `Trimesh.volume` (surface integral by the divergence theorem), relative
  difference at most 1e-9.
* Self-intersection: pymeshlab's "select self intersecting faces"
  (`compute_selection_by_self_intersections_per_face`, VCG `Clean::SelfIntersections`):
  the sets of flagged faces are compared. VCG tests faces that share one vertex by the edge
  opposite it, shrunk halfway toward the shared vertex, and never counts faces that share an
  edge; kinetrace tests the whole opposite edge exactly and counts coplanar fold-overs. The
  script prints every difference and fails if the sets differ by more than `--max-diff`
  faces (default 0), not counting faces at a pinch (distinct vertices within 1e-6 of one
  point, where exact predicates and VCG's tolerances legitimately disagree about touching).
"""

import argparse
import json
import pathlib
import sys

import numpy as np
import pymeshlab
import trimesh


def pinch_faces(tm, faces):
    """The faces of `faces` with a vertex within 1e-6 (relative to the mesh size) of a
    vertex of another index."""
    if not faces:
        return set()
    v = np.asarray(tm.vertices)
    tol = 1e-6 * float(np.linalg.norm(v.max(0) - v.min(0)))
    tree = __import__("scipy.spatial", fromlist=["cKDTree"]).cKDTree(v)
    close = {i for i, j in tree.query_pairs(tol)} | {j for i, j in tree.query_pairs(tol)}
    return {f for f in faces if any(int(x) in close for x in tm.faces[f])}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir", type=pathlib.Path)
    ap.add_argument("--max-diff", type=int, default=0)
    args = ap.parse_args()
    results = json.loads((args.dir / "results.json").read_text())
    worst_rel = 0.0
    failures = []
    total_ours = total_theirs = total_common = 0
    print(f"{'case':<22} {'volume':>12} {'rel diff':>10} {'ours':>5} {'meshlab':>7} {'common':>6}")
    for case in results["cases"]:
        path = args.dir / case["obj"]
        tm = trimesh.load(path, process=False, force="mesh")
        vol = float(tm.volume)
        rel = abs(vol - case["volume"]) / max(abs(vol), 1e-300)
        worst_rel = max(worst_rel, rel)
        if rel > 1e-9:
            failures.append(f"{case['name']}: volume {case['volume']!r} vs trimesh {vol!r} (rel {rel:.2e})")

        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(path))
        m = ms.current_mesh()
        if m.face_number() != len(tm.faces):
            failures.append(f"{case['name']}: pymeshlab loaded {m.face_number()} faces, expected {len(tm.faces)}")
            continue
        ms.compute_selection_by_self_intersections_per_face()
        theirs = set(np.nonzero(ms.current_mesh().face_selection_array())[0].tolist())
        ours = set(case["faces"])
        common = ours & theirs
        total_ours += len(ours)
        total_theirs += len(theirs)
        total_common += len(common)
        print(f"{case['name']:<22} {case['volume']:>12.6f} {rel:>10.1e} {len(ours):>5} {len(theirs):>7} {len(common):>6}")
        diff = ours ^ theirs
        # A pinch: where LBS collapses a ring onto the bone (the candy wrapper at 180 degrees)
        # distinct vertices land within float noise of one point. The exact predicates see the
        # faces there as apart; VCG's tolerances see them touching. Such faces are listed, not
        # counted as disagreement.
        pinched = pinch_faces(tm, diff)
        if pinched:
            print(f"{'':<22} {len(pinched)} differing face(s) at a pinch (distinct vertices within 1e-6 of one "
                  f"point): {len(pinched & ours)} kinetrace only, {len(pinched & theirs)} pymeshlab only")
        diff -= pinched
        if len(diff) > args.max_diff:
            failures.append(
                f"{case['name']}: faces only kinetrace flags {sorted(ours - theirs)}, only pymeshlab {sorted(theirs - ours)}"
            )
    print(f"worst volume relative difference: {worst_rel:.2e}")
    print(f"flagged faces: kinetrace {total_ours}, pymeshlab {total_theirs}, both {total_common}")
    if failures:
        print("DISAGREEMENT:")
        for f in failures:
            print("  " + f)
        sys.exit(1)
    print("kinetrace agrees with trimesh (volume) and pymeshlab (self-intersecting faces)")


if __name__ == "__main__":
    main()
