#!/usr/bin/env python3
"""Pyroclast's single and multiple scattering against Mitsuba 3's path tracer on homogeneous balls
(issue 14).

For each ball (optical radius sigma_t·R, albedo c/κ) lit by a sun from the front, the side or
behind, it renders:
  - Pyroclast (`lighting = "lit"`, single scattering): a puff with octaves = 0 and a small
    edge softness, a near-homogeneous ball of radius 1 (the edge ramp's middle at r = 1);
  - Mitsuba's volpath with max_depth = 2 (single scattering: the same integral, an independent
    renderer) and with every order (max_depth = -1, no Russian roulette).
and prints, per ball, the ratio of Pyroclast's image mean to Mitsuba's single scattering (1
where both compute the format's integral) and the share of the light that single scattering
carries. With --scattering multiple, Pyroclast renders every order and is compared with
Mitsuba's every order: the ratio of the means and the largest pixel difference over the
brightest value. --matched gives Mitsuba Pyroclast's own soft-edged ball as a 256³ grid
(a heterogeneous medium in a cube) instead of a hard sphere, so that a back-lit rim is the same
medium in both (use a softness the grid resolves: --softness 0.1). Mitsuba's images are kept in
build/mitsuba-cache; $PYROCLAST names another binary to compare.

The mapping: Pyroclast's density ρ = sigma_t with κ = 1, colour c = albedo; a directional light
of F = 1 is Mitsuba's directional emitter of irradiance 4π (Pyroclast's P ≡ 1 is the phase
1/4π); a sphere with a null BSDF and a homogeneous isotropic interior; the same pinhole camera.

Usage: bench/mitsuba_setup.sh, then
  build/mitsuba-venv/bin/python bench/mitsuba_compare.py [--res 48] [--spp 1024] [--quick]
      [--scattering multiple] [--matched --softness 0.1] [--radii 2,8] [--only 32,0.99,behind]
(after `make`: it runs build/pyroclast). --quick: optical radius 8 only.
"""
import argparse
import os
import time

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(here)
llvm = os.path.join(root, "build", "mitsuba-venv", "llvm", "usr", "lib", "x86_64-linux-gnu", "libLLVM-19.so")
os.environ.setdefault("DRJIT_LIBLLVM_PATH", llvm)

import mitsuba as mi  # noqa: E402
import numpy as np  # noqa: E402

from ball_scene import render_ball  # noqa: E402

mi.set_variant("llvm_ad_rgb")

SUNS = {"front": (0.3, 0.3, 1.0), "side": (1.0, 0.3, 0.0), "behind": (0.3, 0.3, -1.0)}
SOFTNESS = 0.01  # the puff's edge ramp, in its implicit function's units: about 0.005 world units (--softness)


def render(shape, sun, max_depth, res, spp):
    # The comparison's camera, sun (F = 1: irradiance 4π) and volpath around `shape`.
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": max_depth, "rr_depth": 1 << 30},
        "sensor": {"type": "perspective", "fov": 40, "fov_axis": "y",
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "shape": shape,
        "sun": {"type": "directional", "direction": [-d for d in sun], "irradiance": 4 * np.pi},
    })
    return np.array(mi.render(scene))[..., 0]


def mitsuba_ball(sigma_t, albedo, sun, max_depth, res, spp):
    return render({"type": "sphere", "radius": 1.0, "bsdf": {"type": "null"},
                   "interior": {"type": "homogeneous", "sigma_t": float(sigma_t), "albedo": float(albedo),
                                "phase": {"type": "isotropic"}}}, sun, max_depth, res, spp)


def mitsuba_matched_ball(sigma_t, albedo, sun, max_depth, res, spp, softness, voxels=256):
    # Pyroclast's own ball as a heterogeneous medium: ρ = σ_t·clamp((a − d²)/s, 0, 1) with
    # a = 1 + s/2 (octaves = 0) on a voxels³ grid over its bounding cube, trilinear, so that both
    # renderers see the same soft edge.
    a = 1 + softness / 2
    R = np.sqrt(a)
    x = (np.arange(voxels) + 0.5) / voxels * 2 * R - R
    z, y, xx = np.meshgrid(x, x, x, indexing="ij")
    rho = np.clip((a - (xx * xx + y * y + z * z)) / softness, 0, 1).astype(np.float32)[..., None]
    medium = {"type": "heterogeneous", "albedo": float(albedo), "scale": float(sigma_t),
              "sigma_t": {"type": "gridvolume", "grid": mi.VolumeGrid(rho),
                          "to_world": mi.ScalarTransform4f().translate([-R, -R, -R]).scale([2 * R] * 3)},
              "phase": {"type": "isotropic"}}
    return render({"type": "cube", "to_world": mi.ScalarTransform4f().scale([R] * 3), "bsdf": {"type": "null"},
                   "interior": medium}, sun, max_depth, res, spp)


def cached_mitsuba_ball(sigma_t, albedo, sun, max_depth, res, spp, matched=None):
    # Mitsuba's images take minutes: kept in build/mitsuba-cache by their parameters.
    folder = os.path.join(root, "build", "mitsuba-cache")
    os.makedirs(folder, exist_ok=True)
    key = f"{sigma_t:g}_{albedo:g}_{'_'.join(f'{x:g}' for x in sun)}_{max_depth}_{res}_{spp}"
    key += f"_matched{matched:g}.npy" if matched else ".npy"
    path = os.path.join(folder, key)
    if os.path.exists(path):
        return np.load(path)
    if matched:
        image = mitsuba_matched_ball(sigma_t, albedo, sun, max_depth, res, spp, matched)
    else:
        image = mitsuba_ball(sigma_t, albedo, sun, max_depth, res, spp)
    np.save(path, image)
    return image


def pyroclast_ball(sigma_t, albedo, sun, res, softness=SOFTNESS, samples=16, scattering="single"):
    return render_ball(sigma_t, albedo, sun, res, softness, lambda path: np.array(mi.Bitmap(path))[..., 0], samples,
                       scattering)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--res", type=int, default=48)
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--radii", default="2,8,32", help="optical radii, comma-separated")
    ap.add_argument("--softness", type=float, default=SOFTNESS, help="the Pyroclast ball's edge ramp")
    # 16: Mitsuba's pixels are box-filtered means of 1024 rays, and at the limb of a dense ball
    # 2×2 rays miss that mean (optical radius 32, albedo 0.99, from the side: 11.5% of the
    # brightest value at 4 rays, 8.7% at 16, 8.2% at 64).
    ap.add_argument("--samples", type=int, default=16, help="Pyroclast's rays per pixel, a square")
    ap.add_argument("--only", help="one ball: RADIUS,ALBEDO,SUN (e.g. 32,0.99,behind)")
    ap.add_argument("--scattering", choices=["single", "multiple"], default="single",
                    help="multiple: Pyroclast's every order against Mitsuba's")
    ap.add_argument("--matched", action="store_true",
                    help="give Mitsuba Pyroclast's own soft-edged ball as a 256³ grid (use with --softness 0.1)")
    ap.add_argument("--save", help="a folder for each ball's images (.npy: Pyroclast, [Mitsuba single,] Mitsuba all orders)")
    args = ap.parse_args()
    radii = [8] if args.quick else [float(r) for r in args.radii.split(",")]
    balls = [(r, a, n) for r in radii for a in (0.8, 0.99, 0.999) for n in SUNS]
    if args.only:
        r, a, n = args.only.split(",")
        balls = [(float(r), float(a), n)]
    if args.scattering == "multiple":
        print("| optical radius | albedo | sun | Pyroclast / Mitsuba mean | largest pixel difference / brightest | s |")
    else:
        print("| optical radius | albedo | sun | Pyroclast / Mitsuba single | single / all orders | s |")
    print("|---|---|---|---|---|---|")
    fractions, ratios, worst = [], [], []
    for sigma_t, albedo, name in balls:
        sun = SUNS[name]
        t = time.time()
        p = pyroclast_ball(sigma_t, albedo, sun, args.res, args.softness, args.samples, args.scattering)
        every = cached_mitsuba_ball(sigma_t, albedo, sun, -1, args.res, args.spp,
                                    args.softness if args.matched else None)
        if args.scattering == "multiple":
            ratios.append(p.mean() / every.mean())
            worst.append(np.abs(p - every).max() / every.max())
            print(f"| {sigma_t:g} | {albedo:g} | {name} | {ratios[-1]:.3f} | {worst[-1]:.3f} | "
                  f"{time.time() - t:.0f} |", flush=True)
            if args.save:
                np.save(os.path.join(args.save, f"{sigma_t:g}_{albedo:g}_{name}.npy"), np.stack([p, every]))
            continue
        single = cached_mitsuba_ball(sigma_t, albedo, sun, 2, args.res, args.spp,
                                     args.softness if args.matched else None)
        fractions.append(single.mean() / every.mean())
        print(f"| {sigma_t:g} | {albedo:g} | {name} | {p.mean() / single.mean():.3f} | "
              f"{single.mean() / every.mean():.3f} | {time.time() - t:.0f} |", flush=True)
        if args.save:
            np.save(os.path.join(args.save, f"{sigma_t:g}_{albedo:g}_{name}.npy"), np.stack([p, single, every]))
    if ratios:
        off = [abs(r - 1) for r in ratios]
        print(f"mean off by {np.mean(off):.1%} on average, {max(off):.1%} at worst; "
              f"largest pixel difference {max(worst):.1%} of the brightest")
    else:
        print(f"single scattering carries {min(fractions):.1%} to {max(fractions):.1%} of the light, "
              f"{np.mean(fractions):.1%} on average")


if __name__ == "__main__":
    main()
