"""usd-core's own skinning of a UsdSkel file, for the comparison tests.

    python skin.py FILE.usd* OUT.json SECONDS...

For each time (seconds from the stage's startTimeCode, timeCode = start + seconds *
timeCodesPerSecond) it writes the skinned points of every skinned Mesh, in stage traversal
order, by UsdSkel itself: the blend shapes first (the animation's weights remapped to the
mesh's skel:blendShapes, UsdSkel.BlendShapeQuery.ComputeSubShapeWeights, which picks and
weighs the in-between shapes, then ComputeDeformedPoints), then UsdSkel.Cache ->
SkelQuery.ComputeSkinningTransforms -> SkinningQuery.ComputeSkinnedPoints (the mesh's
skinningMethod, in skeleton space), then the Skeleton's local-to-world transform. The points are converted into kinetrace's space (Y up,
metres) the way kinetrace documents it (anim/src/import/usd/units.rs): a Z-up stage is turned
by -90 degrees about X, then everything is scaled by metersPerUnit.
"""

import json
import sys

from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt


def blend_shaped(skel_query, target, points, code):
    """`points` deformed by the mesh's blend shapes at `code` (unchanged when it has none)."""
    binding = UsdSkel.BindingAPI(target.GetPrim())
    anim = skel_query.GetAnimQuery()
    if not binding.GetBlendShapeTargetsRel().GetTargets() or not anim:
        return points
    weights = anim.ComputeBlendShapeWeights(code)
    mapper = target.GetBlendShapeMapper()
    if mapper and not mapper.IsNull():
        weights = mapper.Remap(weights)
    query = UsdSkel.BlendShapeQuery(binding)
    sub_weights, shape_indices, sub_indices = query.ComputeSubShapeWeights(weights)
    points = Vt.Vec3fArray(points)
    ok = query.ComputeDeformedPoints(
        sub_weights,
        shape_indices,
        sub_indices,
        query.ComputeBlendShapePointIndices(),
        query.ComputeSubShapePointOffsets(),
        points,
    )
    assert ok, f"{target.GetPrim().GetPath()}: blend shapes failed"
    return points


def main():
    path, out, seconds = sys.argv[1], sys.argv[2], [float(s) for s in sys.argv[3:]]
    stage = Usd.Stage.Open(path)
    tcps = stage.GetTimeCodesPerSecond()
    start = stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 0.0
    up = UsdGeom.GetStageUpAxis(stage)
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    convert = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), -90)) if up == UsdGeom.Tokens.z else Gf.Matrix4d(1)
    convert = convert * Gf.Matrix4d().SetScale(mpu)
    cache = UsdSkel.Cache()
    meshes = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Root):
            continue
        root = UsdSkel.Root(prim)
        cache.Populate(root, Usd.PrimDefaultPredicate)
        for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
            skel_query = cache.GetSkelQuery(binding.GetSkeleton())
            for target in binding.GetSkinningTargets():
                meshes.append((target.GetPrim().GetPath(), skel_query, target))
    # Stage traversal order (what kinetrace documents), whatever order the bindings came in.
    order = {p.GetPath(): i for i, p in enumerate(stage.Traverse())}
    meshes.sort(key=lambda m: order[m[0]])
    result = {"meshes": [str(m[0]) for m in meshes], "seconds": seconds, "frames": []}
    for s in seconds:
        code = Usd.TimeCode(start + s * tcps)
        frame = []
        for path, skel_query, target in meshes:
            xforms = skel_query.ComputeSkinningTransforms(code)
            points = UsdGeom.Mesh(stage.GetPrimAtPath(path)).GetPointsAttr().Get(code)
            points = blend_shaped(skel_query, target, points, code)
            assert target.ComputeSkinnedPoints(xforms, points, code), f"{path}: skinning failed"
            to_world = UsdGeom.Xformable(skel_query.GetSkeleton().GetPrim()).ComputeLocalToWorldTransform(code)
            m = to_world * convert
            frame.append([list(m.Transform(Gf.Vec3d(p))) for p in points])
        result["frames"].append(frame)
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main()
