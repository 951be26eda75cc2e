#!/usr/bin/env python3
"""Mitsuba 3's own Cornell box (`mitsuba.cornell_box()`), the reference of prt's area lights.

  render    the scene dictionary exactly as the package ships it (geometry, reflectances,
            emitter radiance, camera), with a box pixel filter in place of its Gaussian (prt's
            pixels are box-filtered), the given resolution, samples, seed and max_depth; EXR out.
  geometry  per object: bounding box, surface area, vertex and face counts, as printed into
            crates/ifield/tests/gi_cornell.rs (prt's copy of the scene is checked against it).

Mitsuba's `max_depth` D is prt's `--max-depth` D - 1 (prt counts surface interactions).
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from meshio import write_exr_rgb  # noqa: E402

import mitsuba as mi  # noqa: E402

mi.set_variant("scalar_rgb")

OBJECTS = ["floor", "ceiling", "back", "green-wall", "red-wall", "small-box", "large-box", "light"]


def scene_dict(width: int, height: int, spp: int, seed: int, max_depth: int) -> dict:
    d = mi.cornell_box()
    d["integrator"] = {"type": "path", "max_depth": int(max_depth)}
    s = d["sensor"]
    s["film"]["width"] = int(width)
    s["film"]["height"] = int(height)
    s["film"]["rfilter"] = {"type": "box"}
    s["sampler"] = {"type": "independent", "sample_count": int(spp), "seed": int(seed)}
    return d


def render(args) -> int:
    scene = mi.load_dict(scene_dict(args.width, args.height, args.spp, args.seed, args.max_depth))
    img = np.array(mi.render(scene, spp=args.spp), dtype=np.float32)[..., :3]
    write_exr_rgb(args.out, img)
    print(f"mitsuba cornell_box(): {args.width}x{args.height}, {args.spp} spp, max_depth {args.max_depth}, "
          f"mean {img.reshape(-1, 3).mean(0)} -> {args.out}")
    return 0


def geometry(_args) -> int:
    d = mi.cornell_box()
    for k in OBJECTS:
        sd = dict(d[k])
        sd["bsdf"] = {"type": "diffuse"}
        sh = mi.load_dict(sd)
        b = sh.bbox()
        print(k, [round(float(x), 6) for x in b.min], [round(float(x), 6) for x in b.max],
              "area", round(float(sh.surface_area()), 6), "vertices", sh.vertex_count(), "faces", sh.face_count())
    for k in ["white", "green", "red"]:
        print(k, d[k]["reflectance"]["value"])
    print("light radiance", d["light"]["emitter"]["radiance"]["value"])
    print("camera fov", d["sensor"]["fov"], d["sensor"]["fov_axis"])
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render")
    r.add_argument("--width", type=int, default=128)
    r.add_argument("--height", type=int, default=128)
    r.add_argument("--spp", type=int, default=256)
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--max-depth", type=int, default=8, help="Mitsuba's max_depth (-1: unbounded)")
    r.add_argument("--out", required=True)
    sub.add_parser("geometry")
    a = ap.parse_args(argv)
    return render(a) if a.cmd == "render" else geometry(a)


if __name__ == "__main__":
    sys.exit(main())
