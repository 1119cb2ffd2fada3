"""Run inside Blender's Python (the ``bpy`` wheel): import BVH files, report posed joint heads, export.

Usage: ``python _blender_side.py job.json out.json``. ``job.json`` is a list of
``{"path": ..., "export": ... or null, "up": "y" or "z"}``; each file is imported with the
settings in DESIGN.md (rotate_mode NATIVE, no fps scaling, scale 1; a Y-up file with axis_forward
-Z, axis_up Y, a Z-up one with axis_forward Y, axis_up Z, which Blender leaves as it is), every
pose bone's head is read in world space at every frame and mapped back into the file's axes
(for a Y-up file Blender's (x, y, z) is BVH (x, z, -y)), and the armature is exported again
when asked.
Writes ``{"files": [{"path", "names", "frames", "fps", "heads": [[[x, y, z], ...], ...]}]}``.
"""
from __future__ import annotations

import json
import sys

import bpy


def main(job_path: str, out_path: str) -> None:
    with open(job_path, encoding="utf-8") as fh:
        job = json.load(fh)
    results = []
    for item in job:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        zup = item.get("up", "y") == "z"
        bpy.ops.import_anim.bvh(filepath=item["path"], rotate_mode="NATIVE",
                                axis_forward="Y" if zup else "-Z", axis_up="Z" if zup else "Y",
                                use_fps_scale=False, update_scene_fps=True,
                                update_scene_duration=True, global_scale=1.0)
        arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
        scene = bpy.context.scene
        act = arm.animation_data.action
        first, last = int(round(act.frame_range[0])), int(round(act.frame_range[1]))
        names = [pb.name for pb in arm.pose.bones]
        heads = []
        for f in range(first, last + 1):
            scene.frame_set(f)
            mw = arm.matrix_world
            frame = []
            for pb in arm.pose.bones:
                h = mw @ pb.head
                # Blender (x, y, z) -> the file's axes
                frame.append([h.x, h.y, h.z] if zup else [h.x, h.z, -h.y])
            heads.append(frame)
        if item.get("export"):
            bpy.ops.object.select_all(action="DESELECT")
            arm.select_set(True)
            bpy.context.view_layer.objects.active = arm
            bpy.ops.export_anim.bvh(filepath=item["export"], frame_start=first, frame_end=last,
                                    root_transform_only=False)
        results.append({"path": item["path"], "names": names, "frames": [first, last],
                        "fps": scene.render.fps / scene.render.fps_base, "heads": heads})
    with open(out_path, "w", encoding="utf-8") as fh:
        json.dump({"blender": bpy.app.version_string, "files": results}, fh)


if __name__ == "__main__":
    main(sys.argv[-2], sys.argv[-1])
