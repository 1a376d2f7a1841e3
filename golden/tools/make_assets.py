#!/usr/bin/env python3
"""Generates the binary-ish inputs of the golden cases, so that every input is the
project's own and can be remade: `python3 golden/tools/make_assets.py` (standard library
only) writes

* golden/gltf_textured/bar.gltf: a skinned, textured octagonal bar (two joints, a
  checkerboard base-colour texture embedded as a PNG data URI, a LINEAR rotation
  animation of the upper joint and a STEP translation of the root);
* golden/envmap/sky.exr: a 32x16 equirectangular sky (uncompressed float RGB OpenEXR:
  blue zenith, warm horizon, brown ground, one bright sun patch).
"""
import base64, json, math, os, struct, zlib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def png_rgb(w, h, pixel):
    raw = b"".join(b"\0" + bytes(c for x in range(w) for c in pixel(x, y)) for y in range(h))
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def bar_gltf():
    sides, rings, radius, length = 8, 9, 0.12, 1.0
    pos, uv, joints, weights, idx = [], [], [], [], []
    for r in range(rings):
        y = length * r / (rings - 1)
        s = min(1.0, max(0.0, (y - 0.3) / 0.4))
        s = s * s * (3 - 2 * s)  # smoothstep blend between the joints
        for k in range(sides + 1):  # one seam vertex more, for the texture
            a = 2 * math.pi * k / sides
            pos.append((radius * math.cos(a), y, radius * math.sin(a)))
            uv.append((k / sides, 1 - y / length))
            joints.append((0, 1, 0, 0))
            weights.append((1 - s, s, 0, 0))
    for r in range(rings - 1):
        for k in range(sides):
            a, b = r * (sides + 1) + k, r * (sides + 1) + k + 1
            c, d = a + sides + 1, b + sides + 1
            idx += [a, c, b, b, c, d]
    # Caps: a centre vertex each, fans over the end rings (closed once welded).
    for r, y, w in ((0, 0.0, (1, 0)), (rings - 1, length, (0, 1))):
        centre = len(pos)
        pos.append((0.0, y, 0.0)); uv.append((0.5, 0.5)); joints.append((0, 1, 0, 0)); weights.append((w[0], w[1], 0, 0))
        for k in range(sides):
            a, b = r * (sides + 1) + k, r * (sides + 1) + k + 1
            idx += [centre, a, b] if r == 0 else [centre, b, a]
    n = len(pos)
    buf = bytearray()
    views, accessors = [], []

    def add(data, comp, typ, count, target=None, minmax=None):
        while len(buf) % 4:
            buf.append(0)
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(data), **({"target": target} if target else {})})
        buf.extend(data)
        acc = {"bufferView": len(views) - 1, "componentType": comp, "count": count, "type": typ}
        if minmax:
            acc["min"], acc["max"] = minmax
        accessors.append(acc)
        return len(accessors) - 1

    f32 = lambda rows: b"".join(struct.pack("<%df" % len(r), *r) for r in rows)
    p_acc = add(f32(pos), 5126, "VEC3", n, 34962,
                ([min(p[i] for p in pos) for i in range(3)], [max(p[i] for p in pos) for i in range(3)]))
    uv_acc = add(f32(uv), 5126, "VEC2", n, 34962)
    j_acc = add(b"".join(struct.pack("<4B", *j) for j in joints), 5121, "VEC4", n, 34962)
    w_acc = add(f32(weights), 5126, "VEC4", n, 34962)
    i_acc = add(struct.pack("<%dH" % len(idx), *idx), 5123, "SCALAR", len(idx), 34963)
    ibm = [(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1), (1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -0.5, 0, 1)]
    ibm_acc = add(f32(ibm), 5126, "MAT4", 2)
    times = [0.0, 0.5, 1.0]
    t_acc = add(f32([(t,) for t in times]), 5126, "SCALAR", 3, None, ([0.0], [1.0]))
    rot = [(0, 0, math.sin(a / 2), math.cos(a / 2)) for a in (0.0, math.radians(50), math.radians(90))]
    r_acc = add(f32(rot), 5126, "VEC4", 3)
    tr_acc = add(f32([(0, 0, 0), (0.05, 0, 0), (0.1, 0, 0)]), 5126, "VEC3", 3)
    tex = png_rgb(8, 8, lambda x, y: (230, 200, 60) if (x + y) % 2 else (40, 90, 200))
    doc = {
        "asset": {"version": "2.0", "generator": "kinetrace golden/tools/make_assets.py"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"name": "root", "translation": [0, 0.1, 0], "children": [2]},
            {"name": "bar", "mesh": 0, "skin": 0},
            {"name": "upper", "translation": [0, 0.5, 0]},
        ],
        "skins": [{"joints": [0, 2], "inverseBindMatrices": ibm_acc}],
        "meshes": [{"name": "bar", "primitives": [{"attributes": {"POSITION": p_acc, "TEXCOORD_0": uv_acc,
                    "JOINTS_0": j_acc, "WEIGHTS_0": w_acc}, "indices": i_acc, "material": 0}]}],
        "materials": [{"name": "checker", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                       "metallicFactor": 0.0, "roughnessFactor": 0.8}}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9728, "minFilter": 9728}],
        "images": [{"uri": "data:image/png;base64," + base64.b64encode(tex).decode()}],
        "animations": [{"name": "bend", "samplers": [
            {"input": t_acc, "output": r_acc, "interpolation": "LINEAR"},
            {"input": t_acc, "output": tr_acc, "interpolation": "STEP"}],
            "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}},
                         {"sampler": 1, "target": {"node": 0, "path": "translation"}}]}],
        "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(buf)).decode()}],
        "bufferViews": views,
        "accessors": accessors,
    }
    # The root's own translation is animated (STEP); keep its rest value consistent with frame 0.
    doc["nodes"][0]["translation"] = [0, 0, 0]
    return json.dumps(doc, indent=1) + "\n"


def exr_rgb(w, h, pixel):
    """An uncompressed scanline float RGB OpenEXR file (the format's minimal subset)."""
    def attr(name, typ, data):
        return name.encode() + b"\0" + typ.encode() + b"\0" + struct.pack("<i", len(data)) + data
    chl = b"".join(c.encode() + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for c in "BGR") + b"\0"
    box = struct.pack("<4i", 0, 0, w - 1, h - 1)
    header = (struct.pack("<ii", 20000630, 2) + attr("channels", "chlist", chl)
              + attr("compression", "compression", b"\0") + attr("dataWindow", "box2i", box)
              + attr("displayWindow", "box2i", box) + attr("lineOrder", "lineOrder", b"\0")
              + attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
              + attr("screenWindowCenter", "v2f", struct.pack("<2f", 0, 0))
              + attr("screenWindowWidth", "float", struct.pack("<f", 1.0)) + b"\0")
    lines = []
    for y in range(h):
        px = [pixel(x, y) for x in range(w)]
        data = b"".join(struct.pack("<%df" % w, *[p[c] for p in px]) for c in (2, 1, 0))
        lines.append(struct.pack("<ii", y, len(data)) + data)
    start = len(header) + 8 * h
    offsets, at = [], start
    for l in lines:
        offsets.append(at)
        at += len(l)
    return header + struct.pack("<%dQ" % h, *offsets) + b"".join(lines)


def sky(x, y, w=32, h=16):
    v = (y + 0.5) / h  # 0 = zenith, 1 = nadir
    if v < 0.5:
        t = v / 0.5
        c = (0.25 + 0.7 * t, 0.4 + 0.45 * t, 0.9 - 0.2 * t)
    else:
        c = (0.25, 0.18, 0.12)
    if x in (10, 11) and y == 4:
        c = (40.0, 36.0, 30.0)  # the sun
    return c


if __name__ == "__main__":
    with open(os.path.join(ROOT, "gltf_textured", "bar.gltf"), "w") as f:
        f.write(bar_gltf())
    with open(os.path.join(ROOT, "envmap", "sky.exr"), "wb") as f:
        f.write(exr_rgb(32, 16, sky))
    print("wrote golden/gltf_textured/bar.gltf and golden/envmap/sky.exr")
