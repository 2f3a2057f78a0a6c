#!/usr/bin/env python3
"""Independent references for the soft-edged ball of bench/mitsuba_compare.py, against which
Pyroclast's (and Mitsuba's) images are measured. They share no code with Pyroclast.

The ball is a puff with octaves = 0: ρ = σ·clamp((a − d²)/s, 0, 1), a = 1 + s/2, lit by a sun
of F = 1, seen by the same camera at 40°. Two references:

- Single scattering with an isotropic phase (P ≡ 1) by the integral: a pixel is the mean over
  sub×sub camera rays of

      L = ∫ T(t) · albedo · ρ(x) · Q(x) dt,   T = exp(−∫ρ),   Q(x) = exp(−∫_0^∞ ρ(x + u·ω_l) du),

  Q in closed form (the line integral of the clamp is a piecewise cubic in u) and the camera
  integral by the midpoint rule in steps of --dt.
- Every order of scattering (or the first alone, with --paths), with a Henyey–Greenstein phase
  of --anisotropy, by an analogue path tracer: delta tracking in the ball's own density (no
  grid), the sun at every real collision with Q in the same closed form, --spp paths a pixel
  with random positions in it, in two halves of different seeds whose largest difference is
  the reference's own noise.

Usage: build/venv/bin/python bench/ball_reference.py [--radius 2,8,32] [--albedo 0.8,0.99]
    [--sun front,side,behind] [--scattering single|multiple] [--paths] [--anisotropy 0]
    [--res 48] [--sub 16] [--spp 4096] [--softness 0.1] [--samples 16] [--mitsuba FILE.npy]
It renders Pyroclast with --samples rays a pixel (build/pyroclast, or $PYROCLAST) for each ball
and prints a markdown table: the mean's ratio to the reference's and the largest pixel
difference over the reference's brightest value; given --mitsuba (a cached image of one ball by
bench/mitsuba_compare.py, of the same scattering), Mitsuba's too.
"""
import argparse
import time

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


def hg(mu, g):
    # The format's Henyey–Greenstein lobe times 4π (1 at g = 0), μ = ω_l·n̂.
    return (1 - g * g) / (1 + g * g - 2 * g * mu) ** 1.5


def sample_hg(d, g, u1, u2):
    # Directions about d with density HG(d·d'; g)/4π, d and d' both along the path (from the
    # camera), so that g > 0 keeps it going: the inversion of the lobe's CDF in cos θ = d·d'.
    if g == 0:
        cos = 1 - 2 * u1
    else:
        cos = (1 + g * g - ((1 - g * g) / (1 + g - 2 * g * u1)) ** 2) / (2 * g)
    sin = np.sqrt(np.clip(1 - cos * cos, 0, None))
    phi = 2 * np.pi * u2
    # An orthonormal frame about d (Duff et al. 2017).
    sign = np.where(d[:, 2] >= 0, 1.0, -1.0)
    k = -1 / (sign + d[:, 2])
    m = d[:, 0] * d[:, 1] * k
    e1 = np.stack([1 + sign * d[:, 0] ** 2 * k, sign * m, -sign * d[:, 0]], axis=1)
    e2 = np.stack([m, sign + d[:, 1] ** 2 * k, -d[:, 1]], axis=1)
    return (sin * np.cos(phi))[:, None] * e1 + (sin * np.sin(phi))[:, None] * e2 + cos[:, None] * d


def path_traced(sigma, albedo, sun, res, spp, s, g=0.0, orders="all", seed=1, batch=1 << 20):
    """Every order of scattering (or the first alone, orders="single") by an analogue path tracer:
    delta tracking against the majorant σ in the ball's own density, the sun's light at every
    real collision with its transmittance in closed form (next-event estimation: a sun is a
    delta light), the phase sampled exactly, Russian roulette below a weight of 0.05."""
    rng = np.random.default_rng(seed)
    a = 1 + s / 2
    w = np.array(sun, float) / np.linalg.norm(sun)
    th = np.tan(np.radians(FOV / 2))
    image = np.zeros(res * res)
    pixels = np.repeat(np.arange(res * res), spp)
    for start in range(0, pixels.size, batch):
        pix = pixels[start:start + batch]
        col, row = pix % res + rng.random(pix.size), pix // res + rng.random(pix.size)
        d = np.stack([(col / res * 2 - 1) * th, (1 - row / res * 2) * th, -np.ones(pix.size)], axis=1)
        d /= np.linalg.norm(d, axis=1)[:, None]
        b = d @ EYE
        disc = b * b - (EYE @ EYE - a)
        hit = disc > 0
        pix, d, b, disc = pix[hit], d[hit], b[hit], disc[hit]
        x = EYE + (-b - np.sqrt(disc))[:, None] * d
        left = 2 * np.sqrt(disc)  # distance to where the ray leaves the ball's support
        W = np.ones(pix.size)
        while pix.size:
            t = -np.log1p(-rng.random(pix.size)) / sigma
            inside = t < left
            pix, d, x, left, W, t = pix[inside], d[inside], x[inside], left[inside], W[inside], t[inside]
            x = x + t[:, None] * d
            left = left - t
            rho = np.clip((a - np.einsum("ij,ij->i", x, x)) / s, 0, 1)
            real = rng.random(pix.size) < rho
            if not real.any():
                continue
            xr, dr = x[real], d[real]
            Q = np.exp(-sigma * optical_depth_to_light(xr, w, a, s))
            image += np.bincount(pix[real], W[real] * albedo * hg(dr @ w, g) * Q, minlength=image.size)
            if orders == "single":
                keep = ~real
                pix, d, x, left, W = pix[keep], d[keep], x[keep], left[keep], W[keep]
                continue
            W = np.where(real, W * albedo, W)
            dn = sample_hg(dr, g, rng.random(dr.shape[0]), rng.random(dr.shape[0]))
            bn = np.einsum("ij,ij->i", xr, dn)
            d[real] = dn
            left[real] = -bn + np.sqrt(np.clip(bn * bn - (np.einsum("ij,ij->i", xr, xr) - a), 0, None))
            low = W < 0.05
            survive = rng.random(pix.size) < W / 0.05
            W = np.where(low, 0.05, W)
            keep = ~low | survive
            pix, d, x, left, W = pix[keep], d[keep], x[keep], left[keep], W[keep]
    return image.reshape(res, res) / spp


def pyroclast_image(sigma, albedo, sun, res, samples, s, g=0.0, scattering="single"):
    return render_ball(sigma, albedo, sun, res, s, lambda path: pyroclast.read_image(path)[0][..., 0].astype(np.float64),
                       samples, scattering, g)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--radius", default="32", help="optical radii σ, comma-separated (the ball's radius is 1)")
    ap.add_argument("--albedo", default="0.8", help="albedos, comma-separated")
    ap.add_argument("--sun", default="behind", help=f"suns, comma-separated, of {', '.join(SUNS)}")
    ap.add_argument("--anisotropy", type=float, default=0.0, help="the ball's Henyey–Greenstein g")
    ap.add_argument("--scattering", choices=["single", "multiple"], default="single",
                    help="multiple: every order, against the path tracer")
    ap.add_argument("--paths", action="store_true", help="single scattering's reference by the path tracer too")
    ap.add_argument("--res", type=int, default=48)
    ap.add_argument("--sub", type=int, default=16, help="the integral's rays a pixel, a side")
    ap.add_argument("--dt", type=float, default=2e-4, help="the integral's step, world units")
    ap.add_argument("--spp", type=int, default=4096, help="the path tracer's paths a pixel, in two halves")
    ap.add_argument("--softness", type=float, default=0.1)
    ap.add_argument("--samples", type=int, default=16, help="Pyroclast's rays a pixel, a square")
    ap.add_argument("--mitsuba", help="Mitsuba's image of one ball (.npy, of the same scattering) to measure as well")
    args = ap.parse_args()
    g = args.anisotropy
    radii, albedos, suns = ([float(x) for x in args.radius.split(",")], [float(x) for x in args.albedo.split(",")],
                            args.sun.split(","))
    if unknown := [name for name in suns if name not in SUNS]:
        raise SystemExit(f"--sun {','.join(unknown)}: expected {', '.join(SUNS)}")
    if args.scattering == "single" and not args.paths and g != 0:
        raise SystemExit("the integral is isotropic: use --paths with --anisotropy")
    mitsuba = None
    if args.mitsuba:
        if len(radii) * len(albedos) * len(suns) != 1:
            raise SystemExit("--mitsuba is the image of one ball: give one radius, albedo and sun")
        mitsuba = np.load(args.mitsuba)
    print("| optical radius | albedo | sun | reference | its halves' largest difference | Pyroclast / reference mean "
          "| largest pixel difference / brightest | s |")
    print("|---|---|---|---|---|---|---|---|")
    worst, off = [], []
    for sigma in radii:
        for albedo in albedos:
            for name in suns:
                sun = SUNS[name]
                t = time.time()
                if args.scattering == "single" and not args.paths:
                    ref, noise, method = reference(sigma, albedo, sun, args.res, args.sub, args.softness, args.dt), 0, "integral"
                else:
                    halves = [path_traced(sigma, albedo, sun, args.res, args.spp // 2, args.softness, g,
                                          "all" if args.scattering == "multiple" else "single", seed)
                              for seed in (1, 2)]
                    ref, method = (halves[0] + halves[1]) / 2, f"paths, {args.spp} a pixel"
                    noise = np.abs(halves[0] - halves[1]).max() / ref.max()
                images = {"Pyroclast": pyroclast_image(sigma, albedo, sun, args.res, args.samples, args.softness, g,
                                                       args.scattering)}
                if mitsuba is not None:
                    images["Mitsuba"] = mitsuba
                for who, image in images.items():
                    off.append(abs(image.mean() / ref.mean() - 1))
                    worst.append(np.abs(image - ref).max() / ref.max())
                    label = "" if who == "Pyroclast" else f" ({who})"
                    print(f"| {sigma:g} | {albedo:g} | {name}{label} | {method} | {noise:.2%} | "
                          f"{image.mean() / ref.mean():.4f} | {worst[-1]:.2%} | {time.time() - t:.0f} |", flush=True)
    print(f"means off by {np.mean(off):.2%} on average, {max(off):.2%} at worst; "
          f"largest pixel difference {max(worst):.2%} of the brightest")


if __name__ == "__main__":
    main()
