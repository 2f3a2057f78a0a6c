#!/usr/bin/env python3
"""One puff, single and multiple scattering, against Mitsuba 3's path tracer (issue 14).

Renders scenes/scattering.toml with Pyroclast (scattering "single" and "multiple") and gives
Mitsuba's volpath (every order) the same puff: its density baked by Pyroclast's Python module
(`scene.bake()` to numpy, run in build/venv) as a heterogeneous medium of the same albedo,
trilinear, and the same sun and camera. Prints the image means and the largest pixel
difference from Mitsuba, and writes the three images side by side (sRGB PNG).

Usage: make python; bench/mitsuba_setup.sh; then
  build/mitsuba-venv/bin/python bench/mitsuba_puff.py [--spp 512] [--voxel 0.0133] [-o scenes/scattering.png]
"""
import argparse
import os
import subprocess
import tempfile

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(here)
llvm = os.path.join(root, "build", "mitsuba-venv", "llvm", "usr", "lib", "x86_64-linux-gnu", "libLLVM-19.so")
os.environ.setdefault("DRJIT_LIBLLVM_PATH", llvm)

import mitsuba as mi  # noqa: E402
import numpy as np  # noqa: E402

mi.set_variant("llvm_ad_rgb")

SCENE = os.path.join(root, "scenes", "scattering.toml")
BAKE = """
import sys, numpy as np, pyroclast
scene = pyroclast.Scene.load(sys.argv[1])
grid = scene.bake(voxel_size=float(sys.argv[2]))
np.savez(sys.argv[3], density=grid["density"], origin=np.array(grid["origin"]), voxel_size=grid["voxel_size"])
"""


def pyroclast_image(scattering, tmp):
    out = os.path.join(tmp, scattering + ".exr")
    subprocess.run([os.path.join(root, "build", "pyroclast"), "render", SCENE, "-q", "-o", out,
                    "--set", f"march.scattering={scattering}"], check=True)
    return np.array(mi.Bitmap(out))[..., :3]


def mitsuba_image(tmp, spp, voxel):
    baked = os.path.join(tmp, "puff.npz")
    subprocess.run([os.path.join(root, "build", "venv", "bin", "python"), "-c", BAKE, SCENE, str(voxel), baked],
                   check=True)
    g = np.load(baked)
    rho = g["density"].astype(np.float32)[..., None]
    n = np.array(rho.shape[:3][::-1], dtype=float)  # (nx, ny, nz)
    lo = g["origin"] - 0.5 * g["voxel_size"]
    size = n * float(g["voxel_size"])
    # The scene's values (scenes/scattering.toml): κ = 1, c = 0.98, a sun of F = 0.3
    # (irradiance 4π·F), the camera at z = 4.
    medium = {"type": "heterogeneous", "albedo": 0.98, "scale": 1.0,
              "sigma_t": {"type": "gridvolume", "grid": mi.VolumeGrid(rho),
                          "to_world": mi.ScalarTransform4f().translate(lo.tolist()).scale(size.tolist())},
              "phase": {"type": "isotropic"}}
    sun = (1.0, 0.5, -0.6)
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": -1, "rr_depth": 1 << 30},
        "sensor": {"type": "perspective", "fov": 40, "fov_axis": "y",
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": 160, "height": 160, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "box": {"type": "cube", "bsdf": {"type": "null"}, "interior": medium,
                "to_world": mi.ScalarTransform4f().translate((lo + size / 2).tolist()).scale((size / 2).tolist())},
        "sun": {"type": "directional", "direction": [-d for d in sun], "irradiance": 4 * np.pi * 0.3},
    })
    return np.array(mi.render(scene))[..., :3]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spp", type=int, default=512)
    ap.add_argument("--voxel", type=float, default=0.0133, help="the bake's voxel size for Mitsuba, world units")
    ap.add_argument("-o", "--output", default=os.path.join(root, "scenes", "scattering.png"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        single = pyroclast_image("single", tmp)
        multiple = pyroclast_image("multiple", tmp)
        path = mitsuba_image(tmp, args.spp, args.voxel)
        for name, image in (("single", single), ("multiple", multiple)):
            print(f"Pyroclast {name}: mean {image.mean():.4f} = {image.mean() / path.mean():.3f} of Mitsuba's, largest "
                  f"pixel difference {np.abs(image - path).max() / path.max():.1%} of the brightest")
        # sRGB's transfer function, 8 bits.
        x = np.clip(np.concatenate([single, multiple, path], axis=1), 0, 1)
        srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
        mi.Bitmap(np.round(srgb * 255).astype(np.uint8)).write(args.output)
    print("wrote", args.output)


if __name__ == "__main__":
    main()
