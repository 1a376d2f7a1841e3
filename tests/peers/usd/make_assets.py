"""UsdSkel test files made from the shared glTF samples with usd-core's own authoring API.

    python make_assets.py GLTF_DIR OUT_DIR

For each model (Fox.glb, RiggedFigure.glb, RiggedSimple.glb, CesiumMan) it writes
`<Model>.usda`, `<Model>.usdc` and `<Model>.usdz` (the same stage in the three encodings), and
for CesiumMan a Z-up, centimetre variant (`CesiumMan_zup_cm.usda`), and for the Fox a file that
reaches the Fox through a reference, a payload and a variant set (`Fox_composed.usda`).
OUT_DIR/.done marks a finished run; tests make the files once per cache folder.

The conversion, written to keep the glTF's meaning exactly (so every frame's skinned vertices
can be compared with the glTF's):

* the Skeleton's joints are the skin's joints and every ancestor node of them (so that joint
  paths give the glTF hierarchy); skel space is glTF world space (the Skeleton and SkelRoot
  have no transform). `bindTransforms` are the inverses of the inverse bind matrices (the
  ancestors' world rest matrices where they are not in the skin), `restTransforms` the nodes'
  local TRS. The mesh's `skel:joints` lists the skin's joints in skin order, so the glTF
  JOINTS_0 indices are written unchanged (and the importer's skel:joints remapping is used).
* weights are written normalised (what glTF readers use; see `convert`);
* one Mesh prim per primitive, `points` = the glTF vertices in order, `faceVertexIndices` =
  the triangles, normals and `primvars:st` per vertex (st = (u, 1 - v)), so vertex order is
  the glTF's. Influences are `vertex` primvars with elementSize 4.
* each animation is a SkelAnimation under `/<Model>/Animations/<name>` sampled at the union of
  its channels' key times (timeCode = seconds * 24, timeCodesPerSecond 24): the glTF samplers
  are all LINEAR (checked), and slerp/lerp between keys is what UsdSkel interpolates, so
  sampling at the union of the keys is exact. The first is bound as skel:animationSource.
* the glTF material's base colour factor and texture become a UsdPreviewSurface with a
  UsdUVTexture (the image written beside the file).
"""

import base64
import math
import os
import shutil
import struct
import sys

import numpy as np
import pygltflib
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, UsdUtils, Vt

MODELS = {
    "Fox": "Fox.glb",
    "RiggedFigure": "RiggedFigure.glb",
    "RiggedSimple": "RiggedSimple.glb",
    "CesiumMan": "CesiumMan-embedded-pre2020.gltf",
}
TCPS = 24.0

COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def buffer_bytes(g, path):
    data = []
    for i, b in enumerate(g.buffers):
        if b.uri is None:
            data.append(g.binary_blob())
        elif b.uri.startswith("data:"):
            data.append(base64.b64decode(b.uri.split(",", 1)[1]))
        else:
            with open(os.path.join(os.path.dirname(path), b.uri), "rb") as f:
                data.append(f.read())
    return data


def accessor(g, buffers, index):
    acc = g.accessors[index]
    view = g.bufferViews[acc.bufferView]
    dtype = np.dtype(COMPONENT[acc.componentType])
    width = WIDTH[acc.type]
    elem = dtype.itemsize * width
    stride = view.byteStride or elem
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    raw = buffers[view.buffer]
    rows = [np.frombuffer(raw, dtype=dtype, count=width, offset=start + i * stride) for i in range(acc.count)]
    out = np.array(rows).reshape(acc.count, width)
    if acc.normalized:
        out = out.astype(np.float64) / float(np.iinfo(dtype).max)
    return out


def node_trs(node):
    if node.matrix is not None:
        m = Gf.Matrix4d(*node.matrix)  # column-major glTF = row-vector USD layout
        xf = Gf.Transform(m)
        t, r, s = xf.GetTranslation(), xf.GetRotation().GetQuat(), xf.GetScale()
        return np.array(t), np.array([r.GetImaginary()[0], r.GetImaginary()[1], r.GetImaginary()[2], r.GetReal()]), np.array(s)
    t = np.array(node.translation or [0, 0, 0], dtype=np.float64)
    r = np.array(node.rotation or [0, 0, 0, 1], dtype=np.float64)
    s = np.array(node.scale or [1, 1, 1], dtype=np.float64)
    return t, r, s


def trs_matrix(t, r, s):
    """Row-vector (USD) matrix of scale, then rotation, then translation."""
    q = Gf.Quatd(float(r[3]), Gf.Vec3d(float(r[0]), float(r[1]), float(r[2])))
    m = Gf.Matrix4d().SetScale(Gf.Vec3d(*map(float, s)))
    m = m * Gf.Matrix4d().SetRotate(q)
    m = m * Gf.Matrix4d().SetTranslate(Gf.Vec3d(*map(float, t)))
    return m


def slerp(a, b, u):
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:
        q = a + (b - a) * u
        return q / np.linalg.norm(q)
    th = math.acos(min(1.0, d))
    return (math.sin((1 - u) * th) * a + math.sin(u * th) * b) / math.sin(th)


def sample(times, values, t, is_rotation):
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    k = int(np.searchsorted(times, t, side="right")) - 1
    u = (t - times[k]) / (times[k + 1] - times[k])
    if is_rotation:
        return slerp(values[k], values[k + 1], u)
    return values[k] + (values[k + 1] - values[k]) * u


def prim_name(name, fallback):
    s = "".join(c if c.isalnum() or c == "_" else "_" for c in (name or fallback))
    return s if s and not s[0].isdigit() else "_" + s


def convert(gltf_path, stage_path, model, image_dir):
    g = pygltflib.GLTF2().load(gltf_path)
    buffers = buffer_bytes(g, gltf_path)
    parent = {}
    for i, n in enumerate(g.nodes):
        for c in n.children or []:
            parent[c] = i
    mesh_nodes = [i for i, n in enumerate(g.nodes) if n.mesh is not None and n.skin is not None]
    assert mesh_nodes, f"{gltf_path}: no skinned mesh"
    skin = g.skins[g.nodes[mesh_nodes[0]].skin]
    assert all(g.nodes[i].skin == g.nodes[mesh_nodes[0]].skin for i in mesh_nodes), "one skin per model"
    # Skeleton joints: skin joints and their ancestors, parents before children.
    members = set()
    for j in skin.joints:
        while j is not None and j not in members:
            members.add(j)
            j = parent.get(j)
    roots = [n for n in g.scenes[g.scene or 0].nodes]
    order = []

    def visit(n, path):
        if n in members:
            path = path + [prim_name(g.nodes[n].name, f"node{n}")]
            order.append((n, "/".join(path)))
        for c in g.nodes[n].children or []:
            visit(c, path)

    for r in roots:
        visit(r, [])
    joint_index = {n: k for k, (n, _) in enumerate(order)}
    local = [trs_matrix(*node_trs(g.nodes[n])) for n, _ in order]
    world = []
    for k, (n, _) in enumerate(order):
        p = parent.get(n)
        world.append(local[k] * world[joint_index[p]] if p in joint_index else local[k])
    ibm = accessor(g, buffers, skin.inverseBindMatrices) if skin.inverseBindMatrices is not None else None
    bind = list(world)
    for s, n in enumerate(skin.joints):
        if ibm is not None:
            bind[joint_index[n]] = Gf.Matrix4d(*map(float, ibm[s])).GetInverse()

    stage = Usd.Stage.CreateNew(stage_path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(TCPS)
    root = UsdSkel.Root.Define(stage, f"/{model}")
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, f"/{model}/Skeleton")
    skel.CreateJointsAttr([p for _, p in order])
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray(local))

    # Materials.
    materials = {}
    for mi, mat in enumerate(g.materials or []):
        path = f"/{model}/Materials/{prim_name(mat.name, f'material{mi}')}"
        m = UsdShade.Material.Define(stage, path)
        surf = UsdShade.Shader.Define(stage, path + "/Surface")
        surf.CreateIdAttr("UsdPreviewSurface")
        pbr = mat.pbrMetallicRoughness
        f = pbr.baseColorFactor if pbr and pbr.baseColorFactor else [1, 1, 1, 1]
        surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(pbr.roughnessFactor if pbr and pbr.roughnessFactor is not None else 1.0))
        surf.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(float(pbr.metallicFactor if pbr and pbr.metallicFactor is not None else 1.0))
        if pbr and pbr.baseColorTexture is not None:
            tex = g.textures[pbr.baseColorTexture.index]
            img = g.images[tex.source]
            if img.bufferView is not None:
                view = g.bufferViews[img.bufferView]
                data = buffers[view.buffer][(view.byteOffset or 0):(view.byteOffset or 0) + view.byteLength]
            elif img.uri.startswith("data:"):
                data = base64.b64decode(img.uri.split(",", 1)[1])
            else:
                with open(os.path.join(os.path.dirname(gltf_path), img.uri), "rb") as fh:
                    data = fh.read()
            ext = ".png" if data[:4] == b"\x89PNG" else ".jpg"
            name = f"{model}_texture{tex.source}{ext}"
            with open(os.path.join(image_dir, name), "wb") as fh:
                fh.write(data)
            st = UsdShade.Shader.Define(stage, path + "/st")
            st.CreateIdAttr("UsdPrimvarReader_float2")
            st.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
            uv = UsdShade.Shader.Define(stage, path + "/BaseColor")
            uv.CreateIdAttr("UsdUVTexture")
            uv.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(name))
            uv.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st.ConnectableAPI(), "result")
            uv.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*map(float, f)))
            uv.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
            surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(uv.ConnectableAPI(), "rgb")
        else:
            surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*map(float, f[:3])))
        m.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
        materials[mi] = m

    # Meshes.
    for n in mesh_nodes:
        for pi, prim in enumerate(g.meshes[g.nodes[n].mesh].primitives):
            assert prim.mode in (None, 4), "triangles only"
            name = prim_name(g.nodes[n].name, f"node{n}") + f"_{pi}"
            mesh = UsdGeom.Mesh.Define(stage, f"/{model}/{name}")
            pts = accessor(g, buffers, prim.attributes.POSITION)
            mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in pts]))
            if prim.indices is not None:
                idx = accessor(g, buffers, prim.indices).reshape(-1).astype(int)
            else:
                idx = np.arange(len(pts))
            mesh.CreateFaceVertexCountsAttr([3] * (len(idx) // 3))
            mesh.CreateFaceVertexIndicesAttr([int(i) for i in idx])
            # glTF winds front faces counter-clockwise, USD's default orientation.
            mesh.CreateSubdivisionSchemeAttr("none")
            if prim.attributes.NORMAL is not None:
                nrm = accessor(g, buffers, prim.attributes.NORMAL)
                mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, v)) for v in nrm]))
                mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
            if prim.attributes.TEXCOORD_0 is not None:
                uv = accessor(g, buffers, prim.attributes.TEXCOORD_0)
                pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
                pv.Set(Vt.Vec2fArray([Gf.Vec2f(float(u), 1.0 - float(v)) for u, v in uv]))
            joints = accessor(g, buffers, prim.attributes.JOINTS_0).astype(int)
            weights = accessor(g, buffers, prim.attributes.WEIGHTS_0).astype(np.float64)
            # CesiumMan has 210 vertices whose weights sum to as little as 0.18. glTF readers
            # (three.js, kinetrace) renormalise them; UsdSkel skins with the weights as
            # written and kinetrace refuses USD weights that do not sum to one, so the USD
            # file gets the weights the glTF readers use.
            weights = weights / weights.sum(axis=1, keepdims=True)
            binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
            binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
            binding.CreateJointsAttr([order[joint_index[j]][1] for j in skin.joints])
            binding.CreateJointIndicesPrimvar(False, 4).Set(Vt.IntArray([int(x) for x in joints.reshape(-1)]))
            binding.CreateJointWeightsPrimvar(False, 4).Set(Vt.FloatArray([float(x) for x in weights.reshape(-1)]))
            binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
            if prim.material is not None:
                UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(materials[prim.material])

    # Animations.
    anims = []
    for ai, anim in enumerate(g.animations or []):
        name = prim_name(anim.name, f"animation_{ai}")
        channels = []
        for ch in anim.channels:
            sampler = anim.samplers[ch.sampler]
            assert (sampler.interpolation or "LINEAR") == "LINEAR", "LINEAR samplers only"
            if ch.target.node not in joint_index or ch.target.path == "weights":
                continue
            times = accessor(g, buffers, sampler.input).reshape(-1).astype(np.float64)
            values = accessor(g, buffers, sampler.output).astype(np.float64)
            channels.append((joint_index[ch.target.node], ch.target.path, times, values))
        if not channels:
            continue
        times = sorted(set(float(t) for c in channels for t in c[2]))
        a = UsdSkel.Animation.Define(stage, f"/{model}/Animations/{name}")
        a.CreateJointsAttr([p for _, p in order])
        rest = [node_trs(g.nodes[n]) for n, _ in order]
        ta, ra, sa = a.CreateTranslationsAttr(), a.CreateRotationsAttr(), a.CreateScalesAttr()
        for t in times:
            tr = [r[0].copy() for r in rest]
            ro = [r[1].copy() for r in rest]
            sc = [r[2].copy() for r in rest]
            for k, path, ktimes, kvalues in channels:
                v = sample(ktimes, kvalues, t, path == "rotation")
                {"translation": tr, "rotation": ro, "scale": sc}[path][k] = v
            code = Usd.TimeCode(t * TCPS)
            ta.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, v)) for v in tr]), code)
            ra.Set(Vt.QuatfArray([Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2])) for q in ro]), code)
            sa.Set(Vt.Vec3hArray([Gf.Vec3h(*map(float, v)) for v in sc]), code)
        anims.append((name, times))
    if anims:
        UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateAnimationSourceRel().SetTargets(
            [Sdf.Path(f"/{model}/Animations/{anims[0][0]}")]
        )
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(max(t for _, ts in anims for t in ts) * TCPS)
    stage.GetRootLayer().Save()
    return anims


def composed_fox(out):
    """Fox_composed.usda: the Fox through a payload to a file that references Fox.usdc, with a
    variant set choosing the animation (selection: Walk) and a sublayer that sets metersPerUnit
    and nothing else."""
    with open(os.path.join(out, "Fox_units.usda"), "w") as f:
        f.write('#usda 1.0\n(\n    metersPerUnit = 1\n)\n')
    with open(os.path.join(out, "Fox_asset.usda"), "w") as f:
        f.write('#usda 1.0\n(\n    defaultPrim = "Fox"\n    upAxis = "Y"\n)\n\n'
                'def SkelRoot "Fox" (\n    prepend references = @./Fox.usdc@\n) {}\n')
    variants = "\n".join(
        f'        "{n}" {{\n            rel skel:animationSource = </Fox/Animations/{n}>\n        }}'
        for n in ["Survey", "Walk", "Run"]
    )
    with open(os.path.join(out, "Fox_composed.usda"), "w") as f:
        f.write('#usda 1.0\n(\n    defaultPrim = "Fox"\n    upAxis = "Y"\n    metersPerUnit = 1\n'
                '    timeCodesPerSecond = 24\n    startTimeCode = 0\n    subLayers = [@./Fox_units.usda@]\n)\n\n'
                'def SkelRoot "Fox" (\n    prepend payload = @./Fox_asset.usda@\n'
                '    variants = {\n        string animation = "Walk"\n    }\n'
                '    prepend variantSets = "animation"\n)\n{\n    variantSet "animation" = {\n'
                f'{variants}\n    }}\n}}\n')


def zup_cm(src, dst):
    """CesiumMan_zup_cm.usda: the same model in a Z-up, centimetre stage (a transform on the
    SkelRoot turns the Y-up metre model into it), to test the unit and axis conversion."""
    stage = Usd.Stage.Open(src)
    layer = Sdf.Layer.CreateNew(dst)
    layer.TransferContent(stage.GetRootLayer())
    layer.Save()
    out = Usd.Stage.Open(dst)
    UsdGeom.SetStageUpAxis(out, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(out, 0.01)
    root = UsdGeom.Xformable(out.GetDefaultPrim())
    m = Gf.Matrix4d().SetScale(100.0) * Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), 90))
    root.AddTransformOp().Set(m)
    out.GetRootLayer().Save()


def main():
    gltf_dir, out = sys.argv[1], sys.argv[2]
    if os.path.exists(os.path.join(out, ".done")):
        return
    tmp = out + ".partial"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    for model, file in MODELS.items():
        usda = os.path.join(tmp, f"{model}.usda")
        convert(os.path.join(gltf_dir, file), usda, model, tmp)
        Sdf.Layer.FindOrOpen(usda).Export(os.path.join(tmp, f"{model}.usdc"))
        # A usdz holds its textures: package the usdc (and the images it names) together.
        assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(os.path.join(tmp, f"{model}.usdc")), os.path.join(tmp, f"{model}.usdz"))
    zup_cm(os.path.join(tmp, "CesiumMan.usda"), os.path.join(tmp, "CesiumMan_zup_cm.usda"))
    composed_fox(tmp)
    open(os.path.join(tmp, ".done"), "w").close()
    shutil.rmtree(out, ignore_errors=True)
    os.rename(tmp, out)


if __name__ == "__main__":
    main()
