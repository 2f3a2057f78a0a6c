#!/usr/bin/env python3
"""An independent reference for single scattering on the soft-edged ball of
bench/mitsuba_compare.py, against which Pyroclast's and Mitsuba's images are both measured.

The ball is a puff with octaves = 0: ρ = σ·clamp((a − d²)/s, 0, 1), a = 1 + s/2, lit by a sun
of F = 1 with an isotropic phase (P ≡ 1). A pixel is the mean over sub×sub camera rays of

    L = ∫ T(t) · albedo · ρ(x) · Q(x) dt,   T = exp(−∫ρ),   Q(x) = exp(−∫_0^∞ ρ(x + u·ω_l) du),

Q in closed form (the line integral of the clamp is a piecewise cubic in u) and the camera
integral by the midpoint rule in steps of --dt. It shares no code with Pyroclast.

Usage: build/venv/bin/python bench/ball_reference.py [--radius 32] [--albedo 0.8] [--sun behind]
    [--res 48] [--sub 16] [--softness 0.1] [--samples 16] [--mitsuba FILE.npy]
It renders Pyroclast with --samples rays a pixel (build/pyroclast, or $PYROCLAST) and prints the
largest pixel difference over the reference's brightest value, for Pyroclast and, given
--mitsuba (a cached image of bench/mitsuba_compare.py, max_depth = 2), for Mitsuba.
"""
import argparse

import numpy as np

import pyroclast
from ball_scene import render_ball

SUNS = {"front": (0.3, 0.3, 1.0), "side": (1.0, 0.3, 0.0), "behind": (0.3, 0.3, -1.0)}
EYE = np.array([0.0, 0.0, 4.0])
FOV = 40.0


def clamp_integral(u, c2, s):
    # ∫_0^u clamp((c2 − x²)/s, 0, 1) dx for u ≥ 0: 1 up to the core, the ramp's cubic to its edge.
    core = np.sqrt(np.clip(c2 - s, 0, None))
    edge = np.sqrt(np.clip(c2, 0, None))
    ramp = lambda x: (c2 * x - x ** 3 / 3) / s  # noqa: E731
    ue = np.clip(u, core, edge)
    return np.minimum(u, core) + np.where(edge > core, ramp(ue) - ramp(core), 0)


def optical_depth_to_light(p, w, a, s):
    # ∫_0^∞ clamp((a − |p + u·w|²)/s, 0, 1) du: the chord's whole integral halved, less or plus
    # the part between its middle and p.
    u0 = p @ w
    c2 = a - (np.einsum("...i,...i->...", p, p) - u0 ** 2)
    half = clamp_integral(np.sqrt(np.clip(c2, 0, None)), c2, s)
    return np.where(c2 > 0, half - np.sign(u0) * clamp_integral(np.abs(u0), c2, s), 0)


def reference(sigma, albedo, sun, res, sub, s, dt):
    a = 1 + s / 2
    w = np.array(sun, float) / np.linalg.norm(sun)
    th = np.tan(np.radians(FOV / 2))
    image = np.zeros((res, res))
    for row in range(res):
        for col in range(res):
            total = 0.0
            for j in range(sub):
                for i in range(sub):
                    d = np.array([((col + (i + 0.5) / sub) / res * 2 - 1) * th,
                                  (1 - (row + (j + 0.5) / sub) / res * 2) * th, -1.0])
                    d /= np.linalg.norm(d)
                    b = EYE @ d
                    disc = b * b - (EYE @ EYE - a)
                    if disc <= 0:
                        continue
                    t = np.arange(-b - np.sqrt(disc), -b + np.sqrt(disc), dt) + dt / 2
                    x = EYE + t[:, None] * d
                    rho = sigma * np.clip((a - np.einsum("ij,ij->i", x, x)) / s, 0, 1)
                    T = np.exp(-(np.cumsum(rho) - rho / 2) * dt)  # to each step's middle
                    Q = np.exp(-sigma * optical_depth_to_light(x, w, a, s))
                    total += np.sum(T * albedo * rho * Q) * dt
            image[row, col] = total / (sub * sub)
    return image


def pyroclast_image(sigma, albedo, sun, res, samples, s):
    return render_ball(sigma, albedo, sun, res, s, lambda path: pyroclast.read_image(path)[0][..., 0].astype(np.float64),
                       samples)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--radius", type=float, default=32, help="optical radius σ (the ball's radius is 1)")
    ap.add_argument("--albedo", type=float, default=0.8)
    ap.add_argument("--sun", choices=SUNS, default="behind")
    ap.add_argument("--res", type=int, default=48)
    ap.add_argument("--sub", type=int, default=16, help="the reference's rays a pixel, a side")
    ap.add_argument("--dt", type=float, default=2e-4, help="the reference's step, world units")
    ap.add_argument("--softness", type=float, default=0.1)
    ap.add_argument("--samples", type=int, default=16, help="Pyroclast's rays a pixel, a square")
    ap.add_argument("--mitsuba", help="Mitsuba's image (.npy, max_depth = 2) to measure as well")
    args = ap.parse_args()
    sun = SUNS[args.sun]
    ref = reference(args.radius, args.albedo, sun, args.res, args.sub, args.softness, args.dt)
    images = {f"Pyroclast, {args.samples} rays a pixel":
              pyroclast_image(args.radius, args.albedo, sun, args.res, args.samples, args.softness)}
    if args.mitsuba:
        images["Mitsuba"] = np.load(args.mitsuba)
    lit = ref > 0.01 * ref.max()
    for name, image in images.items():
        d = np.abs(image - ref) / ref.max()
        print(f"{name}: largest difference {d.max():.2%} of the brightest, mean {d[lit].mean():.3%} where lit; "
              f"mean / reference {image.mean() / ref.mean():.4f}")


if __name__ == "__main__":
    main()
