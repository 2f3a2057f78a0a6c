#!/usr/bin/env python3
"""Writes the cloud bank of issue 12: N puffs scattered in one box, as a points CSV and a scene.

The box is x in [-2.5, 2.5], y in [-1, 1.5], z in [-1.5, 0.5]; every puff has radius (3/N)^(1/3),
so that the bank always holds the volume of three unit puffs; the demo's camera pulled back to
z = 9 and its two lights. The layout is fixed by N and the seed (Python's own Mersenne Twister).

Usage: bench/cloud_bank.py N OUT_DIR [--seed S] [--fine]
  --fine   frequency 1.7/r: the default puff's look at the smaller size
Writes OUT_DIR/bank_N.csv and OUT_DIR/bank_N.toml (bank_N_fine.* with --fine).
"""
import argparse
import os
import random


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("n", type=int)
    ap.add_argument("out_dir")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fine", action="store_true")
    args = ap.parse_args()
    n = args.n
    radius = (3.0 / n) ** (1.0 / 3.0)
    rng = random.Random(args.seed * 1000003 + n)
    name = f"bank_{n}" + ("_fine" if args.fine else "")
    os.makedirs(args.out_dir, exist_ok=True)
    with open(os.path.join(args.out_dir, name + ".csv"), "w") as f:
        f.write("x,y,z\n")
        for _ in range(n):
            f.write(f"{rng.uniform(-2.5, 2.5):.6f},{rng.uniform(-1, 1.5):.6f},{rng.uniform(-1.5, 0.5):.6f}\n")
    frequency = f"frequency = {1.7 / radius:.6f}\n" if args.fine else ""
    with open(os.path.join(args.out_dir, name + ".toml"), "w") as f:
        f.write(f"""# The cloud bank of issue 12: {n} puffs of radius {radius:.4f}, written by bench/cloud_bank.py.
format = 4

[image]
width = 1280
height = 720
background = [0.015, 0.02, 0.035]

[camera]
position = [0, 0.6, 9]
look_at = [0, 0.3, 0]
fov = 40

[march]
step = 0.01

[[light]]
position = [6, 7, 5]
color = [1.0, 0.85, 0.65]

[[light]]
position = [-7, 1, 3]
color = [0.2, 0.28, 0.45]

[[points]]
file = "{name}.csv"
radius = {radius:.6f}
{frequency}""")


if __name__ == "__main__":
    main()
