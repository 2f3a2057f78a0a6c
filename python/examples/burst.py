"""A burst of particles, written as one points CSV per frame for scenes/burst.toml.

    build/venv/bin/python python/examples/burst.py out/burst             # 24 frames of 400 particles
    build/pyroclast render scenes/burst.toml -o out/burst.####.png --frames 1-24

Each particle leaves a small sphere around the origin at frame 1 with a random velocity,
mostly outwards and upwards, and then flies ballistically: gravity pulls it down while air drag
slows it (v' = g − k·v, solved exactly). As it flies its puff grows (the smoke expands), its
density falls (it thins and fades) and its colour cools from a hot orange to grey. World units
are the scene's: y is up, right-handed, and one unit is about a metre of a small explosion.

Columns written: x, y, z (world units), radius, r, g, b (linear albedo), density, seed (the
particle's id, so that a particle keeps its noise from frame to frame), age (seconds; not a
key, so `pyroclast check` lists it as ignored).

With --fire (scenes/fireball_burst.toml, scene format 5) each particle also carries a
`temperature`, its core's in kelvin: 5450 K as it leaves, cooling towards 450 K with a time
constant of a third of a second (the blackbody then fades from white-yellow through orange to
an ember), and its smoke is dark soot instead of the cooling orange albedo.
"""

import argparse
import os

import numpy as np

GRAVITY = np.array([0.0, -1.5, 0.0])  # world units / s²
DRAG = 2.2  # 1/s: k in v' = g − k·v


def simulate(count, frames, fps, seed, fire=False):
    """Yields (frame, columns) for frames 1…frames (a temperature column last with `fire`)."""
    rng = np.random.default_rng(seed)
    # Directions on the upper part of the sphere: a burst from the ground.
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 1] = np.abs(d[:, 1]) * 0.8 + 0.2
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    speed = 3.5 * rng.uniform(0.3, 1.0, size=(count, 1)) ** 0.5
    v0 = speed * d
    x0 = 0.15 * d
    r0 = rng.uniform(0.07, 0.12, size=count)
    ids = np.arange(1, count + 1)
    hot = np.array([1.0, 0.55, 0.2])
    ash = np.array([0.55, 0.53, 0.5])
    if fire:  # soot: the fire's own light shows, the smoke only scatters a little of the key's
        hot = ash = np.array([0.16, 0.15, 0.14])
    # Each particle's own cooling: some burn a little longer.
    burn = rng.uniform(0.25, 0.45, size=count)
    for frame in range(1, frames + 1):
        t = (frame - 1) / fps + 0.05  # seconds since the burst
        # x(t) = x0 + (v0 − g/k)(1 − e^(−kt))/k + g·t/k
        decay = (1 - np.exp(-DRAG * t)) / DRAG
        x = x0 + (v0 - GRAVITY / DRAG) * decay + GRAVITY * (t / DRAG)
        # Smoke expands fastest while it is fast, then keeps spreading slowly.
        radius = r0 * (1 + 1.6 * (1 - np.exp(-2.0 * t)) + 0.3 * t)
        # The same mass in a growing puff: density falls with its volume, floored so that old
        # smoke stays visible.
        density = np.maximum(8.0 * (r0 / radius) ** 1.5, 2.0)
        cool = np.clip(t / 0.8, 0, 1)[..., None] * np.ones((count, 1))
        color = (1 - cool) * hot + cool * ash
        columns = [x, radius, color, density, ids, np.full(count, t)]
        if fire:
            columns.append(450 + 5000 * np.exp(-t / burn))
        yield frame, np.column_stack(columns)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out_dir", help="folder for burst.####.csv (scenes/burst.toml reads out/burst)")
    ap.add_argument("--count", type=int, default=400, help="particles (default 400)")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--fps", type=float, default=24)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--fire", action="store_true", help="a temperature per particle, and soot (scene format 5)")
    args = ap.parse_args()
    os.makedirs(args.out_dir, exist_ok=True)
    header = "x,y,z,radius,r,g,b,density,seed,age" + (",temperature" if args.fire else "")
    fmt = ["%.6f"] * 8 + ["%d", "%.4f"] + (["%.1f"] if args.fire else [])
    for frame, columns in simulate(args.count, args.frames, args.fps, args.seed, args.fire):
        path = os.path.join(args.out_dir, f"burst.{frame:04d}.csv")
        np.savetxt(path, columns, delimiter=",", header=header, comments="", fmt=fmt)
    print(f"wrote {args.frames} frames of {args.count} particles to {args.out_dir}/burst.####.csv")


if __name__ == "__main__":
    main()
