"""Exports glTF samples to FBX with Blender (PyPI bpy), for kinetrace's FBX reference tests.

    .venv/bin/python export_fbx.py IN.glb OUT.fbx

An empty scene imports IN with Blender's glTF importer and writes OUT with Blender's FBX
exporter (io_scene_fbx). Export settings, and why:
  - add_leaf_bones=False: Blender otherwise appends an "_end" bone to every chain, joints
    the glTF does not have;
  - bake_anim_use_all_actions=True, bake_anim_use_nla_strips=False: one animation stack per
    glTF animation (Blender names them "<object>|<action>");
  - bake_anim_simplify_factor=0: every frame keyed, no curve simplification (the default
    1.0 drops keys within a tolerance, an error the comparison would measure);
  - bake_anim_step=1, the scene's frame rate set from the glTF importer's;
  - axis_up='Y', axis_forward='-Z', apply_unit_scale=True, global_scale=1,
    apply_scale_options='FBX_SCALE_ALL': Blender's own conversion from its Z-up scene, with
    the unit scale written as the file's unit (the default FBX_SCALE_NONE instead gives every
    root object a scale of 100 in a centimetre file, so every joint of the rig is scaled
    100x and its geometry 0.01x); the reader converts axes and unit back (kinetrace through
    ufbx's target axes and unit);
  - embed_textures=True, path_mode='COPY': textures inside the FBX;
  - use_armature_deform_only=False: every glTF node that is a joint stays one;
  - rotations resampled by slerp at every frame before the export: Blender's glTF importer
    keys quaternion components as separate linear F-curves, so between the glTF's keys it
    interpolates component-wise (nlerp), where glTF interpolates by slerp; with a key on
    every frame the baked FBX holds glTF's rotations at every frame (the Fox's Run is keyed
    at 20.7 keys per second, RiggedFigure has two keys 1.25 s apart);
  - the objects Blender's glTF importer makes as custom bone shapes (an "Icosphere" mesh that
    only draws bones in the viewport) are deleted before the export, or they would be
    exported as a mesh the glTF does not have.
"""
import sys

import bpy

# The settings of every kinetrace FBX export (the module docs say why each); also used by
# make_golden_bar.py.
EXPORT_SETTINGS = dict(
    use_selection=False,
    add_leaf_bones=False,
    bake_anim=True,
    bake_anim_use_all_actions=True,
    bake_anim_use_nla_strips=False,
    bake_anim_use_all_bones=True,
    bake_anim_force_startend_keying=True,
    bake_anim_step=1.0,
    bake_anim_simplify_factor=0.0,
    axis_up="Y",
    axis_forward="-Z",
    apply_unit_scale=True,
    apply_scale_options="FBX_SCALE_ALL",
    global_scale=1.0,
    embed_textures=True,
    path_mode="COPY",
    use_armature_deform_only=False,
    use_mesh_modifiers=False,
)


def slerp_every_frame(action) -> None:
    """Inserts a slerped key at every whole frame between an action's quaternion keys."""
    from mathutils import Quaternion

    groups = {}
    for fc in action.fcurves:
        if fc.data_path.endswith("rotation_quaternion"):
            groups.setdefault(fc.data_path, {})[fc.array_index] = fc
    for curves in groups.values():
        if len(curves) != 4:
            continue
        fcs = [curves[i] for i in range(4)]
        frames = sorted({round(k.co.x, 6) for fc in fcs for k in fc.keyframe_points})
        if len(frames) < 2:
            continue
        keys = [(f, Quaternion([fc.evaluate(f) for fc in fcs])) for f in frames]
        new = []
        for (f0, q0), (f1, q1) in zip(keys, keys[1:]):
            f = int(f0) + 1
            while f < f1:
                if abs(f - f0) > 1e-6 and abs(f - f1) > 1e-6:
                    new.append((f, q0.slerp(q1, (f - f0) / (f1 - f0))))
                f += 1
        for f, q in new:
            for i, fc in enumerate(fcs):
                fc.keyframe_points.insert(f, q[i], options={"FAST"}).interpolation = "LINEAR"
        for fc in fcs:
            fc.update()


def main(src: str, dst: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=src)
    shapes = set()
    for obj in bpy.data.objects:
        if obj.type == "ARMATURE" and obj.pose:
            for bone in obj.pose.bones:
                if bone.custom_shape is not None:
                    shapes.add(bone.custom_shape.name)
                    bone.custom_shape = None
    for name in shapes:
        bpy.data.objects.remove(bpy.data.objects[name], do_unlink=True)
    scene = bpy.context.scene
    for action in bpy.data.actions:
        slerp_every_frame(action)
    # Every action's frame range, so each stack bakes its own span.
    bpy.ops.export_scene.fbx(filepath=dst, **EXPORT_SETTINGS)
    print(f"exported {src} -> {dst} at {scene.render.fps} fps")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
