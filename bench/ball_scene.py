"""The soft-edged ball that bench/mitsuba_compare.py and bench/ball_reference.py render with
Pyroclast: a puff with octaves = 0 at the origin, ρ = σ·clamp((a − d²)/s, 0, 1) with
a = 1 + s/2, lit by a sun of F = 1, seen from (0, 0, 4) with a 40° field of view."""
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def render_ball(sigma_t, albedo, sun, res, softness, read, samples=16, scattering="single", anisotropy=0.0):
    """Renders the ball with build/pyroclast (or $PYROCLAST) in a temporary folder and returns
    read(path of its EXR)."""
    # Δs small enough for the ramp (the format's density·Δs/(softness·r) ≤ 0.8).
    step = min(0.01, 0.8 * softness / sigma_t)
    scene = f"""format = 5
[image]
width = {res}
height = {res}
samples = {samples}
[camera]
position = [0, 0, 4]
look_at = [0, 0, 0]
fov = 40
[march]
step = {step}
lighting = "lit"
scattering = "{scattering}"
[[light]]
type = "directional"
direction = [{sun[0]}, {sun[1]}, {sun[2]}]
[[puff]]
center = [0, 0, 0]
octaves = 0
thickness = {1 + softness / 2}
softness = {softness}
density = {sigma_t}
color = [{albedo}, {albedo}, {albedo}]
anisotropy = {anisotropy}
"""
    binary = os.environ.get("PYROCLAST", os.path.join(ROOT, "build", "pyroclast"))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "ball.toml")
        with open(path, "w") as f:
            f.write(scene)
        out = os.path.join(tmp, "ball.exr")
        subprocess.run([binary, "render", path, "-q", "-o", out], check=True)
        return read(out)
