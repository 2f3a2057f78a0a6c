"""A wedge from Python: the demo's middle puff at three thicknesses, side by side.

    build/venv/bin/python python/examples/wedge.py out/wedge.png
"""

import pathlib
import sys

import numpy as np

import pyroclast

root = pathlib.Path(__file__).resolve().parents[2]
out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "wedge.png")

scene = pyroclast.Scene.load(root / "scenes" / "demo.toml")
scene.image.width, scene.image.height = 320, 320
scene.camera.look_at = scene.puffs[1].center  # entries count from 0 in Python
scene.camera.fov = 30
frames = []
for thickness in (0.3, 0.6, 1.0):
    scene.puffs[1].thickness = thickness
    frames.append(scene.render(progress=lambda f: print(f"\ra = {thickness}: {f:4.0%}", end="")))
    print()
# Side by side, composited over the scene's background by write_image.
pyroclast.write_image(out, np.concatenate(frames, axis=1), background=scene.image.background)
print(f"wrote {out}")
