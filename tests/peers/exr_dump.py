"""Reads an EXR with the official OpenEXR Python bindings (an implementation independent of
the Rust `exr` crate that wrote it) and prints, as JSON, its size, its channels with their
pixel type, mean and a few sampled pixels, and its string header attributes. With
`--pixels`, every channel's values too, row by row (non-finite values by name).

Usage: exr_dump.py [--pixels] FILE.exr
"""
import json
import sys

import numpy as np
import OpenEXR


def num(x):
    """JSON has no infinities: non-finite values become their names."""
    x = float(x)
    return x if np.isfinite(x) else str(x)


def main(path, pixels):
    with OpenEXR.File(path, separate_channels=True) as f:
        header = f.header()
        channels = f.channels()
        out = {"channels": {}, "attributes": {}}
        for name, ch in channels.items():
            px = np.asarray(ch.pixels)
            h, w = px.shape[:2]
            out["width"], out["height"] = int(w), int(h)
            flat = px.astype(np.float64).ravel()
            samples = [num(flat[i]) for i in range(0, flat.size, max(1, flat.size // 7))]
            out["channels"][name] = {
                "dtype": str(px.dtype),
                "mean": num(flat.mean()),
                "finite_mean": num(flat[np.isfinite(flat)].mean()) if np.isfinite(flat).any() else None,
                "samples": samples,
            }
            if pixels:
                values = px.ravel()
                if values.dtype.kind == "u":
                    out["channels"][name]["pixels"] = [int(v) for v in values]
                else:
                    out["channels"][name]["pixels"] = [num(v) for v in values]
        for k, v in header.items():
            if isinstance(v, (str, bytes)):
                out["attributes"][k] = v.decode() if isinstance(v, bytes) else v
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    args = sys.argv[1:]
    want_pixels = "--pixels" in args
    files = [a for a in args if a != "--pixels"]
    if len(files) != 1:
        sys.exit(__doc__)
    main(files[0], want_pixels)
