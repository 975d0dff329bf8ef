#!/usr/bin/env python3
"""Builds a Mitsuba 3 scene from a shaketrack scene description (scene.json written by
`shaketrack::render::mitsuba::export_scene`) and renders its film crop.

Conventions (see README.md): OpenCV pixel (u, v) is Mitsuba film coordinate (u + 0.5, v + 0.5);
fov_axis = "x" with fov = 2 atan(W / 2 fx); principal_point_offset = 0.5 - (c + 0.5) / size
(sign reversed against OpenCV); camera-to-world columns [-r0, -r1, r2, C] for OpenCV rotation
rows r0..r2 and centre C; rectangle textures' rows run with the rectangle's local +y.

Usage: python3 render/export_mitsuba.py SCENE.json OUT.png [--variant scalar_rgb] [--spp N]
                                        [--pass-spp P]
Writes OUT.png as 16-bit *linear* RGB (round(65535 L)), the crop only. With --pass-spp P < N
it renders N / P passes of P samples (sampler seeds 0, 1, ...) and averages them: the llvm
variant holds all of a pass's samples in memory (a full 4K frame at 1024 spp would need some
34 GB); the time reported is the sum of the passes' render times.
"""
import argparse
import json
import math
import os
import sys
import time


def build(desc, base_dir, mi, spp=None):
    cam = desc["camera"]
    W, H = cam["width"], cam["height"]
    fx = cam["fx"]
    if abs(cam["fy"] - fx) > 1e-9 * fx:
        raise ValueError("Mitsuba's perspective camera needs square pixels (fx == fy)")
    R = cam["R"]
    C = cam["centre"]
    c2w = [[-R[0][i], -R[1][i], R[2][i], C[i]] for i in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
    crop = desc["crop"]
    spp = spp or desc["spp"]
    scene = {
        "type": "scene",
        "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0},
        "sensor": {
            "type": "perspective",
            "fov_axis": "x",
            "fov": math.degrees(2.0 * math.atan(W / (2.0 * fx))),
            "principal_point_offset_x": 0.5 - (cam["cx"] + 0.5) / W,
            "principal_point_offset_y": 0.5 - (cam["cy"] + 0.5) / H,
            "near_clip": 0.5,
            "far_clip": 10000.0,
            "to_world": mi.ScalarTransform4f(c2w),
            "film": {
                "type": "hdrfilm",
                "width": W,
                "height": H,
                "crop_offset_x": crop["x0"],
                "crop_offset_y": crop["y0"],
                "crop_width": crop["width"],
                "crop_height": crop["height"],
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
            "sampler": {"type": "stratified", "sample_count": spp, "seed": 0},
        },
        "sun": {
            "type": "directional",
            "direction": [-v for v in desc["sun"]["to_sun"]],
            "irradiance": {"type": "rgb", "value": [desc["sun"]["irradiance"]] * 3},
        },
    }
    for p in desc["planes"]:
        scene["plane_" + p["name"]] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f(p["to_world"]),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": p["albedo"]}},
        }
    # Walls (vertical rectangles under the roof and solid towers): only their shadows are seen.
    for w in desc.get("walls", []):
        scene["wall_" + w["name"]] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f(w["to_world"]),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": w["albedo"]}},
        }
    for t in desc["targets"]:
        scene["target_" + t["id"]] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f(t["to_world"]),
            "bsdf": {
                "type": "diffuse",
                "reflectance": {
                    "type": "bitmap",
                    "filename": os.path.join(base_dir, t["texture"]),
                    "raw": True,
                    "filter_type": "bilinear",
                },
            },
        }
    return scene, spp


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--spp", type=int, default=None)
    ap.add_argument("--pass-spp", type=int, default=None)
    a = ap.parse_args()
    import mitsuba as mi

    mi.set_variant(a.variant)
    with open(a.scene) as f:
        desc = json.load(f)
    scene_dict, spp = build(desc, os.path.dirname(os.path.abspath(a.scene)), mi, a.spp)
    t0 = time.time()
    scene = mi.load_dict(scene_dict)
    t1 = time.time()
    import drjit as dr

    per = a.pass_spp or spp
    if spp % per != 0:
        raise ValueError(f"--spp {spp} is not a multiple of --pass-spp {per}")
    passes = spp // per
    img = None
    render_s = 0.0
    for i in range(passes):
        ta = time.time()
        one = mi.render(scene, spp=per, seed=i)
        # Dr.Jit evaluates lazily: force the render (and wait for it) before taking the time.
        dr.eval(one)
        dr.sync_thread()
        render_s += time.time() - ta
        img = one if img is None else img + one
        dr.eval(img)
    if passes > 1:
        img = img / passes
        dr.eval(img)
    t2 = t1 + render_s
    bmp = mi.Bitmap(img).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt16, srgb_gamma=False)
    bmp.write(a.out)
    info = {"mitsuba": mi.__version__, "variant": a.variant, "spp": spp, "passes": passes, "load_s": t1 - t0, "render_s": t2 - t1}
    print(json.dumps(info))
    return info


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
