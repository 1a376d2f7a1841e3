"""Makes golden/fbx_bar/bar.fbx, kinetrace's own FBX golden rig, with Blender (PyPI bpy):

    .venv/bin/python make_golden_bar.py OUT.fbx

A 2 m bar (Z up in Blender, 0.3 m square, 16 segments) skinned to a two-bone armature by
height (vertex groups blended over the middle fifth), a red-orange Principled material, and
an action "Bend" that bends the upper bone 70 degrees about X and back over 24 frames at 24
fps, the lower bone turning 20 degrees about Z. Exported with the settings of export_fbx.py
(binary FBX 7.4, Y up, unit scale applied to the file, no leaf bones, every frame baked).
Deterministic for a given bpy; the result is committed, so this runs only to remake it.
"""
import math
import sys

import bpy
import bmesh  # after bpy: bpy's module sets up bmesh's

from export_fbx import EXPORT_SETTINGS


def main(dst: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    # The exporter names the stack of the active action after the scene.
    scene.name = "Bend"
    scene.render.fps = 24
    scene.frame_start, scene.frame_end = 0, 24

    arm_data = bpy.data.armatures.new("BarArmature")
    arm = bpy.data.objects.new("BarRig", arm_data)
    scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    lower = arm_data.edit_bones.new("lower")
    lower.head, lower.tail = (0, 0, 0), (0, 0, 1)
    upper = arm_data.edit_bones.new("upper")
    upper.head, upper.tail = (0, 0, 1), (0, 0, 2)
    upper.parent = lower
    upper.use_connect = True
    bpy.ops.object.mode_set(mode="OBJECT")

    mesh = bpy.data.meshes.new("Bar")
    bm = bmesh.new()
    segments, half = 16, 0.15
    rings = []
    for i in range(segments + 1):
        z = 2.0 * i / segments
        rings.append([bm.verts.new((x, y, z)) for x, y in ((-half, -half), (half, -half), (half, half), (-half, half))])
    for a, b in zip(rings, rings[1:]):
        for k in range(4):
            bm.faces.new((a[k], a[(k + 1) % 4], b[(k + 1) % 4], b[k]))
    bm.faces.new(list(reversed(rings[0])))
    bm.faces.new(rings[-1])
    bm.to_mesh(mesh)
    bm.free()
    bar = bpy.data.objects.new("Bar", mesh)
    scene.collection.objects.link(bar)
    bar.parent = arm
    mod = bar.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    g_lower, g_upper = bar.vertex_groups.new(name="lower"), bar.vertex_groups.new(name="upper")
    for v in mesh.vertices:
        t = min(max((v.co.z - 0.8) / 0.4, 0.0), 1.0)
        if t < 1.0:
            g_lower.add([v.index], 1.0 - t, "REPLACE")
        if t > 0.0:
            g_upper.add([v.index], t, "REPLACE")

    mat = bpy.data.materials.new("BarMaterial")
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.8, 0.3, 0.1, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.6
    mesh.materials.append(mat)

    action = bpy.data.actions.new("Bend")
    arm.animation_data_create().action = action
    pose_upper, pose_lower = arm.pose.bones["upper"], arm.pose.bones["lower"]
    for pb in (pose_upper, pose_lower):
        pb.rotation_mode = "XYZ"
    for frame, bend, turn in ((0, 0, 0), (12, 70, 20), (24, 0, 0)):
        pose_upper.rotation_euler = (math.radians(bend), 0, 0)
        pose_lower.rotation_euler = (0, math.radians(turn), 0)
        pose_upper.keyframe_insert("rotation_euler", frame=frame)
        pose_lower.keyframe_insert("rotation_euler", frame=frame)

    # export_fbx.py's settings; the one action only, and no textures to embed.
    settings = dict(EXPORT_SETTINGS, bake_anim_use_all_actions=False)
    bpy.ops.export_scene.fbx(filepath=dst, **settings)
    print(f"wrote {dst}")


if __name__ == "__main__":
    main(sys.argv[1])
