"""kinetrace vs Blender Cycles: equal-quality time on the reference scene (../reference_scene.py).

The ground truth is the high-spp Mitsuba 3 reference of ../mitsuba (the same scene built for
Mitsuba; cached in the work folder). Cycles' images come from render_cycles.py (its own venv,
run first by run.sh). Reported:
* image means of the reference, Cycles and kinetrace (a check that the three scenes agree);
* Cycles' mean FLIP at SPP against the Mitsuba reference and against Cycles' own high-spp
  image (the latter is pure noise, no convention differences: the stricter target);
* the fewest kinetrace spp (ladder of ratio 2^(1/4)) whose FLIP against the Mitsuba reference is no
  larger than the stricter Cycles target, and the two times.
Times are render time only: Cycles' `render()` call (scene sync, BVH, path tracing),
kinetrace's BVH + path tracing from its report; file I/O excluded for both.
"""
import argparse
import json
import os
import sys

import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "mitsuba"))
import compare as mts  # noqa: E402  (the Mitsuba comparison: scene builders, FLIP, kinetrace runner)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinetrace", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--cycles-ref-spp", type=int, default=4096)
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    a = ap.parse_args()

    ref = mts.reference(a.work, a.ref_spp, a.threads, a.variant)
    with open(os.path.join(a.work, "cycles_times.json")) as f:
        ct = json.load(f)
    cyc = np.load(os.path.join(a.work, f"cycles_{a.spp}.npy"))
    cyc_ref = np.load(os.path.join(a.work, f"cycles_{a.cycles_ref_spp}.npy"))
    cyc_secs = ct["seconds"][str(a.spp)]
    print(f"cycles {ct['version']}, {ct['threads']} threads")
    print(f"image mean: mitsuba reference {ref.mean():.5f}, cycles@{a.cycles_ref_spp} {cyc_ref.mean():.5f} "
          f"({100 * (cyc_ref.mean() / ref.mean() - 1):+.2f} %), cycles@{a.spp} {cyc.mean():.5f}")
    f_vs_mts = mts.mean_flip(ref, cyc)
    f_vs_own = mts.mean_flip(cyc_ref, cyc)
    target = min(f_vs_mts, f_vs_own)
    print(f"cycles@{a.spp} mean FLIP: vs mitsuba reference {f_vs_mts:.5f}, vs its own {a.cycles_ref_spp}-spp image "
          f"{f_vs_own:.5f}; target {target:.5f}; cycles time {cyc_secs:.3f} s")

    eq = None
    for spp in mts.spp_ladder(4 * a.spp):
        img, secs, _ = mts.render_kinetrace(a.kinetrace, a.work, spp, a.threads)
        f = mts.mean_flip(ref, img)
        print(f"  kinetrace {spp:4d} spp: FLIP {f:.5f}, {secs:.3f} s, mean {img.mean():.5f}")
        if f <= target:
            eq = (spp, secs, f)
            break
    if eq:
        print(f"equal quality (cycles {a.spp} spp, FLIP {target:.5f}): kinetrace {eq[0]} spp in {eq[1]:.3f} s "
              f"vs cycles {cyc_secs:.3f} s -> kinetrace/cycles time {eq[1] / cyc_secs:.2f}")
    else:
        print(f"equal quality: kinetrace did not reach FLIP {target:.5f} within {4 * a.spp} spp")
    sys.stdout.flush()
    os._exit(0)  # mitsuba/drjit can hang in interpreter shutdown (see ../mitsuba/compare.py)


if __name__ == "__main__":
    main()
