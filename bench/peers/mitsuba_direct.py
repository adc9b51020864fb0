"""Renders a glTF scene of `restir generate --kind many-lights` with Mitsuba 3's `direct`
integrator for a time budget (see README.md beside this file).

usage: mitsuba_direct.py SCENE.glb WIDTH HEIGHT SECONDS SEED OUT.exr [--spp N] [--sampler S]

Reads only what those scenes use: meshes under node matrices, Lambertian base colours,
one-sided emissive materials (KHR_materials_emissive_strength) and one perspective camera.
Each mesh primitive becomes one Mitsuba mesh (restir's writer gives each emissive material a
primitive of its own); an emissive one gets an area emitter whose sampling weight is its
power, so emitters are chosen in proportion to power and points on them by area. Prints one
line: the samples per pixel taken and the seconds the timed launch took.
"""
import json, os, struct, sys, tempfile, time

import numpy as np
import mitsuba as mi

mi.set_variant("llvm_ad_rgb")
import drjit as dr

COMP = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def read_glb(path):
    d = open(path, "rb").read()
    jl = struct.unpack("<I", d[12:16])[0]
    j = json.loads(d[20 : 20 + jl])
    b0 = 20 + jl
    bl = struct.unpack("<I", d[b0 : b0 + 4])[0]
    binc = d[b0 + 8 : b0 + 8 + bl]

    def acc(i):
        a = j["accessors"][i]
        bv = j["bufferViews"][a["bufferView"]]
        off = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
        dt = COMP[a["componentType"]]
        n = NCOMP[a["type"]]
        # What restir's glTF writer emits; anything else is refused rather than misread.
        assert "sparse" not in a and not a.get("normalized", False), "sparse/normalized accessor"
        assert bv.get("byteStride", n * np.dtype(dt).itemsize) == n * np.dtype(dt).itemsize, "strided"
        arr = np.frombuffer(binc, dtype=dt, count=a["count"] * n, offset=off)
        return arr.reshape(a["count"], n) if n > 1 else arr

    return j, acc


def write_ply(path, pos, faces, normals=None):
    with open(path, "wb") as f:
        hdr = "ply\nformat binary_little_endian 1.0\nelement vertex %d\n" % len(pos)
        hdr += "property float x\nproperty float y\nproperty float z\n"
        if normals is not None:
            hdr += "property float nx\nproperty float ny\nproperty float nz\n"
        hdr += "element face %d\nproperty list uchar int vertex_indices\nend_header\n" % len(faces)
        f.write(hdr.encode())
        v = pos.astype(np.float32)
        if normals is not None:
            v = np.hstack([v, normals.astype(np.float32)])
        f.write(np.ascontiguousarray(v).tobytes())
        fa = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
        fa["n"] = 3
        fa["i"] = faces.astype(np.int32)
        f.write(fa.tobytes())


def scene_dict(path, width, height, seed, sampler, tmp):
    j, acc = read_glb(path)
    mats = j["materials"]
    d = {"type": "scene", "integrator": {"type": "direct"}}
    # Geometry: one PLY per (node, primitive); emitters split by material.
    k = 0
    for node in j["nodes"]:
        assert "children" not in node and not {"translation", "rotation", "scale"} & set(node), (
            "node hierarchies and TRS transforms are not read (restir's writer uses matrices)"
        )
        if "mesh" not in node:
            continue
        m = np.array(node.get("matrix", np.eye(4).flatten()), dtype=np.float64).reshape(4, 4).T
        for prim in j["meshes"][node["mesh"]]["primitives"]:
            pos = acc(prim["attributes"]["POSITION"]).astype(np.float64)
            pos = (pos @ m[:3, :3].T) + m[:3, 3]
            idx = acc(prim["indices"]).reshape(-1, 3)
            mat = mats[prim["material"]]
            e = np.array(mat.get("emissiveFactor", [0, 0, 0]))
            ext = mat.get("extensions", {}).get("KHR_materials_emissive_strength", {})
            e = e * ext.get("emissiveStrength", 1.0)
            fn = os.path.join(tmp, "m%d.ply" % k)
            shape = {"type": "ply", "filename": fn, "face_normals": True}
            if e.max() > 0:
                nrm = acc(prim["attributes"]["NORMAL"]).astype(np.float64)
                nrm = nrm @ np.linalg.inv(m[:3, :3])
                write_ply(fn, pos, idx, nrm)
                shape["face_normals"] = False
                v = pos[idx]
                cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
                area = 0.5 * np.linalg.norm(cross, axis=1).sum()
                lum = 0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2]
                shape["emitter"] = {
                    "type": "area",
                    "radiance": {"type": "rgb", "value": e.tolist()},
                    # Power-proportional selection among the emitter meshes.
                    "sampling_weight": float(np.pi * area * lum),
                }
                shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}}
            else:
                write_ply(fn, pos, idx)
                c = mat.get("pbrMetallicRoughness", {}).get("baseColorFactor", [1, 1, 1, 1])[:3]
                shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": c}}
            d["s%d" % k] = shape
            k += 1
    cam = [n for n in j["nodes"] if "camera" in n][0]
    m = np.array(cam["matrix"], dtype=np.float64).reshape(4, 4).T
    origin = m[:3, 3]
    fwd = -m[:3, 2]
    up = m[:3, 1]
    yfov = j["cameras"][cam["camera"]]["perspective"]["yfov"]
    d["sensor"] = {
        "type": "perspective",
        "fov_axis": "y",
        "fov": float(np.degrees(yfov)),
        "to_world": mi.ScalarTransform4f().look_at(
            origin=origin.tolist(), target=(origin + fwd).tolist(), up=up.tolist()
        ),
        "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"}},
        # Every launch sets its own sample count (`mi.render(spp=...)`); the sampler is built
        # with 16, which its scrambling still depends on.
        "sampler": {"type": sampler, "sample_count": 16, "seed": seed},
    }
    return d


def main():
    a = sys.argv[1:]
    path, width, height, seconds, seed, out = a[0], int(a[1]), int(a[2]), float(a[3]), int(a[4]), a[5]
    fixed_spp = int(a[a.index("--spp") + 1]) if "--spp" in a else None
    sampler = a[a.index("--sampler") + 1] if "--sampler" in a else "multijitter"
    with tempfile.TemporaryDirectory() as tmp:
        scene = mi.load_dict(scene_dict(path, width, height, seed, sampler, tmp))

    def launch(n, i):
        img = mi.render(scene, spp=n, seed=seed * 100003 + i)
        return np.array(img, dtype=np.float64)

    # Each launch costs a fixed overhead (tracing the kernel, 0.1-0.2 s here) besides its samples,
    # so the budget is met as a Mitsuba user would: one launch of N samples, N from the rate of
    # two calibration launches (16 and 64 spp, after one untimed launch of each size; none
    # counted; cached per scene and size).
    if fixed_spp is None:
        name = "mitsuba_rate_%s_%dx%d_%s.txt" % (os.path.basename(path), width, height, sampler)
        key = os.path.join(os.path.dirname(os.path.abspath(out)), name)
        if os.path.exists(key):
            overhead, per_spp = map(float, open(key).read().split())
        else:
            launch(16, 10**6)
            launch(64, 10**6 + 3)  # each size compiles its kernel once
            t = time.perf_counter()
            launch(16, 10**6 + 1)
            t16 = time.perf_counter() - t
            t = time.perf_counter()
            launch(64, 10**6 + 2)
            t64 = time.perf_counter() - t
            per_spp = max((t64 - t16) / 48, t64 / 64 / 2)
            overhead = max(0.0, t16 - 16 * per_spp)
            open(key, "w").write("%g %g\n" % (overhead, per_spp))
        n = max(1, int(round((seconds - overhead) / per_spp)))
    else:
        n = fixed_spp
    # Warm-up at the same size (a new size may compile a kernel of its own), not counted.
    launch(n, 10**6 + 4)
    t0 = time.perf_counter()
    img = launch(n, 0)
    el = time.perf_counter() - t0
    # The samples actually taken: multijitter (and stratified, ldsampler) round n up.
    spp = scene.sensors()[0].sampler().sample_count()
    mi.util.write_bitmap(out, img[:, :, :3].astype(np.float32))
    print("mitsuba spp %d seconds %.3f" % (spp, el))


if __name__ == "__main__":
    main()
