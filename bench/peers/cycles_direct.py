"""Renders a glTF scene with Cycles (Blender 5's `bpy`, its own glTF importer) for a time
budget (see README.md beside this file).

usage: cycles_direct.py SCENE.glb WIDTH HEIGHT SECONDS SEED OUT.exr [--spp N] [--bounces B]

Direct light only (max bounces 0) unless --bounces; the light tree on, the world black, a 1 px
box filter, no denoising, no adaptive sampling, no clamping, 2 threads, the Standard view
transform, a 32-bit EXR. Cycles' time limit excludes scene synchronisation (its render time is
in the EXR's `cycles.ViewLayer.render_time`). Prints one line: the samples per pixel reached
and the seconds of the whole render call.
"""
import os
import re
import sys
import time

import bpy


def main():
    a = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    path, width, height, seconds, seed, out = a[0], int(a[1]), int(a[2]), float(a[3]), int(a[4]), a[5]
    fixed_spp = int(a[a.index("--spp") + 1]) if "--spp" in a else None
    bounces = int(a[a.index("--bounces") + 1]) if "--bounces" in a else 0
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.preferences.addon_enable(module="io_scene_gltf2")
    bpy.ops.import_scene.gltf(filepath=os.path.abspath(path))
    sc = bpy.context.scene
    # glTF emitters are one-sided ("doubleSided": false) and Cycles' emission is two-sided:
    # each emissive material's surface becomes Mix(its shader, black diffuse; Backfacing), and
    # its emission sampling front faces only. The emission strength stays unlinked, so the
    # light tree still weighs each emitter by its colour times strength.
    for mat in bpy.data.materials:
        if not mat.node_tree:
            continue
        nt = mat.node_tree
        emissive = False
        for node in nt.nodes:
            if node.type == "BSDF_PRINCIPLED":
                strength = node.inputs["Emission Strength"]
                col = node.inputs["Emission Color"].default_value
                emissive |= strength.is_linked or (max(col[:3]) > 0 and strength.default_value > 0)
        if not emissive:
            continue
        output = next(n for n in nt.nodes if n.type == "OUTPUT_MATERIAL" and n.is_active_output)
        surface = output.inputs["Surface"].links[0].from_socket
        geo = nt.nodes.new("ShaderNodeNewGeometry")
        black = nt.nodes.new("ShaderNodeBsdfDiffuse")
        black.inputs["Color"].default_value = (0, 0, 0, 1)
        mix = nt.nodes.new("ShaderNodeMixShader")
        nt.links.new(geo.outputs["Backfacing"], mix.inputs["Fac"])
        nt.links.new(surface, mix.inputs[1])
        nt.links.new(black.outputs["BSDF"], mix.inputs[2])
        nt.links.new(mix.outputs["Shader"], output.inputs["Surface"])
        mat.cycles.emission_sampling = "FRONT"
    cams = [o for o in sc.objects if o.type == "CAMERA"]
    sc.camera = cams[0]
    world = bpy.data.worlds.new("black")
    world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    bg.inputs["Color"].default_value = (0, 0, 0, 1)
    bg.inputs["Strength"].default_value = 0.0
    sc.world = world
    r = sc.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    r.threads_mode = "FIXED"
    r.threads = 2
    r.use_persistent_data = False
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.image_settings.color_mode = "RGB"
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0
    sc.view_settings.gamma = 1
    c = sc.cycles
    c.device = "CPU"
    c.samples = fixed_spp if fixed_spp is not None else 1_000_000
    c.time_limit = 0 if fixed_spp is not None else seconds
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.seed = seed
    c.max_bounces = bounces
    c.diffuse_bounces = bounces
    c.glossy_bounces = bounces
    c.transmission_bounces = bounces
    c.transparent_max_bounces = 8
    c.caustics_reflective = True
    c.caustics_refractive = True
    c.sample_clamp_direct = 0
    c.sample_clamp_indirect = 0
    c.use_light_tree = True
    r.filepath = os.path.abspath(out)
    r.use_file_extension = False
    stats = []
    bpy.app.handlers.render_stats.append(lambda s: stats.append(s))
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    el = time.perf_counter() - t0
    done = [int(m) for s in stats for m in re.findall(r"Sample (\d+)/", s)]
    print("cycles spp %d seconds %.3f" % (max(done) if done else -1, el))


if __name__ == "__main__":
    main()
