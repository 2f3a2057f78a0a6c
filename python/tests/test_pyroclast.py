"""The Python API: loading, attribute access, rendering, images, baking, errors."""

import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import pyroclast

ROOT = pathlib.Path(__file__).resolve().parents[2]
DEMO = ROOT / "scenes" / "demo.toml"

SMALL = """
[image]
width = 40
height = 30
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[march]
step = 0.05
[[light]]
position = [3, 4, 3]
[[puff]]
center = [0, 0, 0]
color = [1, 0.6, 0.3]
"""


@pytest.fixture
def scene():
    return pyroclast.Scene.from_toml(SMALL)


def test_load_reads_every_key_with_defaults():
    s = pyroclast.Scene.load(DEMO)
    assert (s.image.width, s.image.height) == (640, 360)
    assert len(s.puffs) == 3 and len(s.lights) == 2
    assert s.march.lighting == "lit"
    assert s.puffs[0].octaves == 6  # a default the file does not write
    assert isinstance(s.camera.position, tuple) and len(s.camera.position) == 3


def test_attribute_edits_change_the_scene_in_place(scene):
    scene.puffs[0].radius = 1.2
    scene.puffs[0].center = [0.5, 0, 0]
    scene.march.step = 0.04
    assert scene.puffs[0].radius == 1.2
    assert scene.puffs[0].center == (0.5, 0.0, 0.0)
    assert "radius = 1.2" in scene.to_toml()
    scene.puffs.append(pyroclast.Puff(center=(1, 0, 0), radius=0.5))
    assert len(scene.puffs) == 2 and scene.puffs[0].density == 8.0


def test_overrides_count_entries_from_one_like_the_command_line():
    s = pyroclast.Scene.from_toml(SMALL, overrides=["puff.1.radius=0.7", "image.width=20"])
    assert s.puffs[0].radius == 0.7 and s.image.width == 20


def test_render_gives_premultiplied_rgba_rows_from_the_top(scene):
    rgba = scene.render(threads=1)
    assert rgba.dtype == np.float32 and rgba.shape == (30, 40, 4)
    assert rgba.flags["C_CONTIGUOUS"]
    alpha = rgba[..., 3]
    assert 0 <= alpha.min() and alpha.max() <= 1
    assert alpha[15, 20] > 0.99, "the puff covers the centre"
    assert alpha[0, 0] == 0, "the corner sees nothing"
    # Moving the puff up moves it towards row 0.
    scene.puffs[0].center = (0, 1.2, 0)
    up = scene.render()
    assert up[:10, :, 3].sum() > rgba[:10, :, 3].sum()


def test_render_is_the_same_whatever_the_thread_count(scene):
    assert np.array_equal(scene.render(threads=1), scene.render(threads=0))


def test_render_matches_the_command_line_bit_for_bit(scene, tmp_path):
    cli = ROOT / "build" / "pyroclast"
    if not cli.exists():
        pytest.skip("build/pyroclast not built")
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(SMALL)
    subprocess.run([cli, "render", scene_file, "-o", tmp_path / "cli.exr", "-q"], check=True)
    from_cli, metadata = pyroclast.read_image(tmp_path / "cli.exr")
    assert np.array_equal(from_cli, scene.render())
    assert "[[puff]]" in metadata["pyroclast:scene"]
    pyroclast.write_image(tmp_path / "py.exr", scene.render())
    assert np.array_equal(pyroclast.read_image(tmp_path / "py.exr")[0], from_cli)


def test_progress_reaches_one(scene):
    seen = []
    scene.render(progress=seen.append)
    assert seen and seen[-1] == 1.0
    assert all(0 <= f <= 1 for f in seen)
    assert seen == sorted(seen)


def test_progress_exception_stops_the_render(scene):
    def boom(fraction):
        raise RuntimeError("stop here")

    scene.image.width = 400
    scene.image.height = 400
    scene.march.step = 0.005
    with pytest.raises(RuntimeError, match="stop here"):
        scene.render(progress=boom)


def test_ctrl_c_stops_a_render(scene):
    scene.image.width = 2000
    scene.image.height = 2000
    scene.march.step = 0.002
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        scene.render()
    timer.join()


@pytest.mark.parametrize("keys", [
    {"step": 1e-9},  # one pixel's march would take hours: stopped inside it
    {"shadows": "exact", "samples": 1024},  # every shadow ray marched
])
def test_ctrl_c_stops_within_a_second(scene, keys):
    # Python's KeyboardInterrupt within a second of the signal, however long a tile takes.
    scene.image.width = 64
    scene.image.height = 36
    if "step" in keys:
        scene.march.step = keys["step"]
    else:
        scene.march.shadows = keys["shadows"]
        scene.image.samples = keys["samples"]
    sent = []

    def interrupt():
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(1.0, interrupt)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        scene.render()
    stopped = time.monotonic()
    timer.join()
    assert stopped - sent[0] < 1.0


def test_a_render_too_large_for_memory_is_a_memory_error(scene):
    # Refused before anything is allocated, with the estimate and the limit (it used to die
    # with std::bad_alloc). The format's largest image: 32768² pixels need 47 GB.
    available = next(int(line.split()[1]) * 1024 for line in open("/proc/meminfo")
                     if line.startswith("MemAvailable:"))
    if available > 40e9:
        pytest.skip("this machine could render it")
    scene.image.width = 32768
    scene.image.height = 32768
    with pytest.raises(MemoryError, match=r"a render of 32768x32768 needs .* GB of memory; .* leaves"):
        scene.render()


def test_scene_error_carries_file_line_column(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[image]\nwidth = 10\nhieght = 3\n")
    with pytest.raises(pyroclast.SceneError) as info:
        pyroclast.Scene.load(bad)
    e = info.value
    assert isinstance(e, ValueError)
    assert (e.file, e.line, e.column) == (str(bad), 3, 1)
    assert "height" in e.message, "suggests the closest key"


def test_invalid_edits_raise_scene_error_on_render(scene):
    scene.puffs[0].radius = -1
    with pytest.raises(pyroclast.SceneError, match="radius: must be > 0"):
        scene.render()
    with pytest.raises(ValueError, match="'emissive', 'lit'"):
        scene.march.lighting = "glowing"
    with pytest.raises(TypeError):
        scene.camera.position = (1, 2)


def test_an_entry_error_says_how_entries_count_and_others_do_not(scene):
    scene.puffs[0].radius = -1
    with pytest.raises(pyroclast.SceneError, match=r"\[\[puff\]\] 1.*puffs\[0\] is \[\[puff\]\] 1"):
        scene.render()
    scene.puffs[0].radius = 1
    scene.march.step = -1
    with pytest.raises(pyroclast.SceneError) as e:
        scene.render()
    assert "step" in str(e.value) and "entries counted" not in str(e.value)


def test_a_wrong_type_names_the_key_and_what_it_takes(scene):
    cases = [
        (lambda: setattr(scene.image, "width", "wide"), "ImageSettings.width: expected an integer, got str 'wide'"),
        (lambda: setattr(scene.march, "step", None), "MarchSettings.step: expected a number, got NoneType None"),
        (lambda: setattr(scene.camera, "position", 3), "CameraSettings.position: expected a sequence of 3 numbers"),
        (lambda: setattr(scene.puffs[0], "seed", -1), "Puff.seed: expected an integer >= 0, got int -1"),
        (lambda: pyroclast.Puff(radius="big"), "Puff.radius: expected a number, got str 'big'"),
        (lambda: pyroclast.Puff(radus=2), "Puff() has no key 'radus' (did you mean 'radius'?)"),
        (lambda: pyroclast.Light((0, 1, 2), (1, 1, 1), 3), "Light() takes at most 2 values by position, got 3"),
        (lambda: pyroclast.Light((0, 1, 2), position=(1, 1, 1)), "Light() got position twice"),
    ]
    for make_error, message in cases:
        with pytest.raises(TypeError) as e:
            make_error()
        assert message in str(e.value)
        assert "incompatible function arguments" not in str(e.value)


def test_entries_print_as_the_call_that_makes_them(scene):
    for entry in [scene.puffs[0], scene.lights[0], scene.image, scene.camera, scene.march,
                  pyroclast.Points("p.csv", scale=2.0), pyroclast.Volume("v.vdb", color_grid="Cd")]:
        text = repr(entry)
        assert text.startswith("pyroclast." + type(entry).__name__ + "(") and " at 0x" not in text
    again = eval(repr(scene.puffs[0]), {"pyroclast": pyroclast})
    assert repr(again) == repr(scene.puffs[0]) and again.center == scene.puffs[0].center
    assert repr(pyroclast.Puff()).startswith("pyroclast.Puff(center=(0.0, 0.0, 0.0), radius=1.0,")


def test_a_points_entry_puff_is_edited_in_place():
    points = pyroclast.Points("p.csv")
    points.puff.radius = 0.25
    assert points.puff.radius == 0.25


def test_distributed_without_dask_says_what_to_install(tmp_path):
    # Dask hidden from the import system: the module's command line says what it needs.
    code = ("import sys; sys.modules['dask'] = None; sys.modules['dask.distributed'] = None; "
            "from pyroclast.distributed import main; sys.exit(main(['s.toml', '-o', 'f.####.png']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert "needs Dask: pip install 'dask[distributed]'" in r.stderr


def test_write_image_formats(scene, tmp_path):
    rgba = scene.render()
    for name in ("a.exr", "a.png", "a.bmp"):
        pyroclast.write_image(tmp_path / name, rgba, background=(0.1, 0.1, 0.1), scene=scene)
        assert (tmp_path / name).stat().st_size > 0
    pyroclast.write_image(tmp_path / "sprite.png", rgba, alpha=True)
    sprite, _ = pyroclast.read_image(tmp_path / "sprite.png")
    assert sprite[0, 0, 3] == 0 and sprite[15, 20, 3] == 1, "transparent outside, opaque core"
    with pytest.raises(ValueError, match="straight alpha"):
        pyroclast.write_image(tmp_path / "sprite.exr", rgba, alpha=True)
    with pytest.raises(ValueError, match="unknown image extension"):
        pyroclast.write_image(tmp_path / "a.jpg", rgba)
    with pytest.raises(TypeError):
        pyroclast.write_image(tmp_path / "b.exr", rgba[..., :3].copy())
    assert not list(tmp_path.glob(".*.tmp")), "no temporary files left"


def test_bake_dense_arrays(scene):
    grid = scene.bake(voxel_size=0.1)
    density, color = grid["density"], grid["color"]
    assert density.dtype == np.float32 and density.ndim == 3
    assert color.shape == density.shape + (3,)
    assert density.max() == pytest.approx(8.0), "the saturated core holds `density`"
    inside = density > 0
    assert np.allclose(color[inside], [1, 0.6, 0.3], atol=1e-6)
    # Voxel [k, j, i] sits at origin + (i, j, k)·voxel_size: the centre voxel is dense.
    h = grid["voxel_size"]
    i, j, k = (int(round(-o / h)) for o in grid["origin"])
    assert density[k, j, i] == pytest.approx(8.0)


def test_bake_vdb_and_render_it_back(scene, tmp_path):
    vdb = tmp_path / "puff.vdb"
    stats = scene.bake(vdb, voxel_size=0.04)
    assert vdb.exists() and stats["active_voxels"] > 0
    lo, hi = stats["bounds"]
    r = scene.puffs[0].bounding_radius
    assert all(-r - 0.04 <= v <= r + 0.04 for v in lo + hi)
    volume = pyroclast.Scene.from_toml(SMALL.replace("[[puff]]\ncenter = [0, 0, 0]\ncolor = [1, 0.6, 0.3]\n", ""))
    volume.format = 2
    volume.volumes.append(pyroclast.Volume(str(vdb), color_grid="color"))
    a, b = scene.render(), volume.render()
    assert np.abs(a - b).mean() < 0.02, "the bake renders like the puff it came from"


def test_missing_volume_file_is_a_scene_error(scene):
    scene.format = 2
    scene.volumes.append(pyroclast.Volume("no_such.vdb"))
    with pytest.raises(pyroclast.SceneError, match="no such file"):
        scene.render()


def test_frames_of_an_animated_scene():
    scene = pyroclast.Scene.load(ROOT / "scenes" / "explosion.toml", overrides=["image.width=24", "image.height=24"])
    assert scene.frames == (1, 24) and scene.fps == 24
    assert scene.puffs[0].evolve == 2.0 and scene.puffs[0].loop == 24
    one, two = scene.render(frame=1), scene.render(frame=2)
    assert not np.array_equal(one, two), "the noise evolves"
    assert np.array_equal(scene.render(frame=1), scene.render()), "the first frame by default"
    assert scene.at_frame(12).lights[1].color != scene.lights[1].color, "keyframed light colour"
    assert pyroclast.parse_frames("1-10:4") == [1, 5, 9]
    assert pyroclast.frame_path("out.####.exr", 7) == "out.0007.exr"


def test_layers_are_the_command_line_aovs(scene, tmp_path):
    layers = scene.render_layers()
    rgba, depth, T = layers["rgba"], layers["depth"], layers["transmittance"]
    assert rgba.shape == (30, 40, 4) and depth.shape == (30, 40) and T.shape == (30, 40)
    assert np.array_equal(rgba, scene.render())
    assert np.array_equal(T, 1 - rgba[..., 3])
    assert depth[0, 0] == 0 and 3.5 < depth[15, 20] < 5, "the puff's front is about 4 units from the camera"
    pyroclast.write_image(tmp_path / "py.exr", rgba, scene=scene, depth=depth, transmittance=True)
    cli = ROOT / "build" / "pyroclast"
    if not cli.exists():
        pytest.skip("build/pyroclast not built")
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(SMALL)
    subprocess.run([cli, "render", scene_file, "-o", tmp_path / "cli.exr", "-q", "--aov", "depth,transmittance"], check=True)
    assert (tmp_path / "py.exr").read_bytes() == (tmp_path / "cli.exr").read_bytes(), "the same file, layers and all"
    with pytest.raises(ValueError, match="need an .exr"):
        pyroclast.write_image(tmp_path / "py.png", rgba, depth=depth)



def test_render_to_file_is_the_command_lines_render(tmp_path):
    cli = ROOT / "build" / "pyroclast"
    if not cli.exists():
        pytest.skip("build/pyroclast not built")
    explosion = ROOT / "scenes" / "explosion.toml"
    small = ["image.width=24", "image.height=16"]
    args = [a for o in small for a in ("--set", o)]
    subprocess.run([cli, "render", explosion, "-o", tmp_path / "cli.##.png", "--frames", "2-3", "-q", *args], check=True)
    scene = pyroclast.Scene.load(explosion, overrides=small)
    seen = []
    report = pyroclast.render_to_file(
        scene, tmp_path / "py.##.png", frames=[2, 3, 99], progress=lambda *p: seen.append(p)
    )
    for f in (2, 3):
        assert (tmp_path / f"py.{f:02}.png").read_bytes() == (tmp_path / f"cli.{f:02}.png").read_bytes()
    assert [r["status"] for r in report["frames"]] == ["rendered", "rendered"]
    assert report["rendered"] == 2 and any("outside the scene's range" in w for w in report["warnings"])
    assert seen[-1] == (3, 1, 2, 1.0), "(frame, index, count, fraction) of the last frame's end"
    again = pyroclast.render_to_file(scene, tmp_path / "py.##.png", frames=[2, 3, 4], skip_existing=True)
    assert [r["status"] for r in again["frames"]] == ["skipped", "skipped", "rendered"]
    with pytest.raises(pyroclast.OutputError, match="need a # run"):
        pyroclast.render_to_file(scene, tmp_path / "one.png", frames=[1, 2])
    with pytest.raises(ValueError, match="straight alpha is for .png"):
        pyroclast.render_to_file(scene, tmp_path / "one.exr", alpha=True)
    stop = threading.Event()
    stop.set()
    with pytest.raises(pyroclast.Cancelled):
        pyroclast.render_to_file(scene, tmp_path / "never.exr", cancel=stop)
    assert not (tmp_path / "never.exr").exists()


def test_render_flipbook_is_the_command_lines_flipbook(tmp_path):
    cli = ROOT / "build" / "pyroclast"
    if not cli.exists():
        pytest.skip("build/pyroclast not built")
    explosion = ROOT / "scenes" / "explosion.toml"
    subprocess.run([cli, "flipbook", explosion, "-o", tmp_path / "cli.png", "--frames", "1-7:2", "--tile", "16", "-q"],
                   check=True)
    scene = pyroclast.Scene.load(explosion)
    report = pyroclast.render_flipbook(scene, tmp_path / "py.png", frames=[1, 3, 5, 7], tile=(16, 16))
    assert report["grid"] == (2, 2) and report["fps"] == scene.fps / 2
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    assert (tmp_path / "py.json").read_text().replace("py.png", "cli.png") == (tmp_path / "cli.json").read_text()


OCIO_CONFIG = """ocio_profile_version: 2
roles:
  default: linear
  scene_linear: linear
displays:
  sRGB:
    - !<View> {name: Gamma 2.2, colorspace: gamma22}
    - !<View> {name: Raw, colorspace: linear}
colorspaces:
  - !<ColorSpace>
    name: linear
    isdata: false
  - !<ColorSpace>
    name: gamma22
    from_scene_reference: !<ExponentTransform> {value: [2.2, 2.2, 2.2, 1], direction: inverse}
"""


def test_colour_management_through_a_config(tmp_path):
    (tmp_path / "config.ocio").write_text(OCIO_CONFIG)
    (tmp_path / "s.toml").write_text("format = 6\n" + SMALL.replace("[image]", '[image]\nocio_config = "config.ocio"'))
    scene = pyroclast.Scene.load(tmp_path / "s.toml")
    rgba = scene.render()
    pyroclast.write_image(tmp_path / "py.png", rgba, background=scene.image.background, scene=scene, frame=1)
    pixels, metadata = pyroclast.read_image(tmp_path / "py.png")
    assert metadata["oiio:ColorSpace"] == "gamma22" and metadata["pyroclast:view"] == "Gamma 2.2"
    # The pixel is floor(255·L^(1/2.2) + 0.5) of the linear render (over a black background).
    expected = np.floor(255 * np.clip(rgba[..., :3], 0, 1) ** (1 / 2.2) + 0.5) / 255
    assert np.abs(pixels[..., :3] - expected).max() <= 1 / 255 + 1e-6, "within one code: OCIO's pow is a float32 one"
    plain = pyroclast.Scene.from_toml(SMALL)
    pyroclast.write_image(tmp_path / "srgb.png", rgba, scene=plain)
    assert pyroclast.read_image(tmp_path / "srgb.png")[1]["oiio:ColorSpace"] == "sRGB"
    assert not np.array_equal(pyroclast.read_image(tmp_path / "srgb.png")[0], pixels)
    scene.image.view = "Raw"
    scene.image.exposure = 1.0
    pyroclast.write_image(tmp_path / "raw.png", rgba, scene=scene)
    raw = pyroclast.read_image(tmp_path / "raw.png")[0]
    assert np.abs(raw[..., :3] - np.floor(255 * np.clip(2 * rgba[..., :3], 0, 1) + 0.5) / 255).max() < 1e-6
    scene.image.view = "Filmic"
    with pytest.raises(pyroclast.SceneError, match="expected one of: Gamma 2.2, Raw"):
        scene.render()
    cli = ROOT / "build" / "pyroclast"
    if not cli.exists():
        pytest.skip("build/pyroclast not built")
    subprocess.run([cli, "render", tmp_path / "s.toml", "-o", tmp_path / "cli.png", "-q"], check=True)
    assert (tmp_path / "cli.png").read_bytes() == (tmp_path / "py.png").read_bytes()
    # $OCIO, as every OCIO application reads it, for a scene that names no config.
    (tmp_path / "plain.toml").write_text(SMALL)
    env = dict(os.environ, OCIO=str(tmp_path / "config.ocio"))
    subprocess.run([cli, "render", tmp_path / "plain.toml", "-o", tmp_path / "env.png", "-q"], check=True, env=env)
    assert np.array_equal(pyroclast.read_image(tmp_path / "env.png")[0], pixels)
    env["OCIO"] = str(tmp_path / "missing.ocio")
    bad = subprocess.run([cli, "render", tmp_path / "plain.toml", "-o", tmp_path / "bad.png", "-q"], env=env,
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "$OCIO" in bad.stderr and not (tmp_path / "bad.png").exists()
    bad = subprocess.run([cli, "render", tmp_path / "plain.toml", "-o", tmp_path / "bad.exr", "-q"], env=env)
    assert bad.returncode == 2, "checked before any render, whatever the output"

POINTS_SCENE = """
format = 4
[image]
width = 48
height = 27
[camera]
position = [0, 0.6, 8]
look_at = [0, 0.3, 0]
fov = 40
[march]
step = 0.05
[[light]]
position = [6, 7, 5]
[[points]]
file = "burst.csv"
density = 6
seed = 10
"""


def _burst(n=40, seed=3):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-1.5, 1.5, size=(n, 3))
    radius = rng.uniform(0.2, 0.5, size=n)
    color = rng.uniform(0.5, 1.0, size=(n, 3))
    return positions, radius, color


def test_add_points_is_the_points_file_bit_for_bit(tmp_path):
    # The same particles as a CSV file of a [[points]] entry and as numpy arrays: the same puffs
    # (seeds from the point's index plus the offset) and the same image bits.
    positions, radius, color = _burst()
    rows = ["x,y,z,radius,r,g,b"] + [
        ",".join(repr(float(v)) for v in (*p, r, *c)) for p, r, c in zip(positions, radius, color)
    ]
    (tmp_path / "burst.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "burst.toml").write_text(POINTS_SCENE)
    from_file = pyroclast.Scene.load(tmp_path / "burst.toml")

    from_numpy = pyroclast.Scene.from_toml(POINTS_SCENE.split("[[points]]")[0])
    template = pyroclast.Puff()
    template.density = 6
    from_numpy.add_points(positions, radius=radius, color=color, puff=template, seed_offset=10)
    assert len(from_numpy.puffs) == len(positions)
    assert from_numpy.puffs[0].seed == 11 and from_numpy.puffs[0].center == tuple(positions[0])

    expanded = from_file.at_frame(1)
    assert len(expanded.puffs) == len(positions)
    a, b = from_file.render(), from_numpy.render()
    assert a.max() > 0.1  # the burst is in view
    assert np.array_equal(a, b)


def test_add_points_checks_its_arrays(scene):
    positions = np.zeros((3, 3))
    with pytest.raises(pyroclast.SceneError, match=r"radius\[2\]: radius must be > 0"):
        scene.add_points(positions, radius=np.array([1.0, 0.5, 0.0]))
    with pytest.raises(pyroclast.SceneError, match="expected 3 rows"):
        scene.add_points(positions, color=np.ones((2, 3)))
    with pytest.raises(pyroclast.SceneError, match=r"positions\[1\]: expected a finite number"):
        scene.add_points(np.array([[0, 0, 0], [np.nan, 0, 0], [0, 0, 0]]))
    with pytest.raises(TypeError):
        scene.add_points(np.zeros((3, 2)))  # not (N, 3)
    before = len(scene.puffs)
    scene.add_points(positions.astype(np.float32), seed=np.array([5, 6, 7]))
    assert [p.seed for p in scene.puffs[before:]] == [5, 6, 7]


def test_points_file_errors_name_file_line_and_column(tmp_path):
    (tmp_path / "burst.csv").write_text("x,y,z\n0,0,0\n1,oops,0\n")
    (tmp_path / "burst.toml").write_text(POINTS_SCENE)
    scene = pyroclast.Scene.load(tmp_path / "burst.toml")
    with pytest.raises(pyroclast.SceneError) as e:
        scene.render()
    assert "burst.csv:3:3" in str(e.value) and "expected a number, got 'oops'" in str(e.value)


def test_light_types_of_format_5():
    scene = pyroclast.Scene.from_toml("format = 5\n[[puff]]\ncenter = [0, 0, -3]\n")
    sun = pyroclast.Light(type="directional", direction=(1, 1, 1), color=(1, 0.9, 0.8))
    spot = pyroclast.Light(type="spot", position=(0, 3, -3), look_at=(0, 0, -3), cone=25, falloff="inverse_square")
    scene.lights.append(sun)
    scene.lights.append(spot)
    assert spot.cone_softness == 5 and spot.falloff == "inverse_square"
    assert "type = 'directional'" in scene.to_toml()
    scene.image.width, scene.image.height = 32, 24
    scene.march.lighting = "lit"
    image = scene.render()
    assert image.shape == (24, 32, 4) and image[..., 0].max() > 0
    with pytest.raises(ValueError, match="Light.type: expected one of 'point', 'directional', 'spot', got 'sun'"):
        sun.type = "sun"
    # A sun in a format-4 scene: validating it says which format to write.
    old = pyroclast.Scene.from_toml("format = 4\n[[puff]]\ncenter = [0, 0, -3]\n")
    old.lights.append(sun)
    with pytest.raises(pyroclast.SceneError, match="needs scene format 5"):
        old.validate()


def test_forward_scattering_lights_a_back_lit_puff():
    text = """format = 5
[image]
width = 32
height = 24
[camera]
position = [0, 0, 4]
[[light]]
type = "directional"
direction = [0.3, 0.3, -1]
[[puff]]
center = [0, 0, -1]
"""
    iso = pyroclast.Scene.from_toml(text)
    forward = pyroclast.Scene.from_toml(text)
    forward.puffs[0].anisotropy = 0.8
    assert "anisotropy = 0.8" in forward.to_toml()
    # Back-lit: a forward lobe sends more of the light on towards the camera.
    assert forward.render()[..., 0].sum() > 1.5 * iso.render()[..., 0].sum()
    with pytest.raises(pyroclast.SceneError, match="anisotropy: must be in \\(-1, 1\\)"):
        pyroclast.Scene.from_toml(text + "anisotropy = 1\n")


def test_a_sky_lights_a_puff_from_above_and_below():
    scene = pyroclast.Scene.from_toml("format = 5\n[image]\nwidth = 24\nheight = 24\n[camera]\nposition = [0, 0, 4]\n"
                                      "[march]\nlighting = \"lit\"\n[sky]\ncolor = [0.2, 0.4, 0.8]\n"
                                      "[[puff]]\ncenter = [0, 0, -1]\n")
    assert scene.sky.color == (0.2, 0.4, 0.8) and scene.sky.ground is None
    blue = scene.render()
    assert blue[12, 12, 2] > 1.5 * blue[12, 12, 0] > 0, "lit by the sky's colour"
    # A dark ground: the lower half of the puff, which sees it more, darkens more.
    scene.sky.ground = (0, 0, 0)
    assert "ground = [ 0.0, 0.0, 0.0 ]" in scene.to_toml()
    dark = scene.render()
    assert 0 < dark[15, 12, 2] < 0.7 * blue[15, 12, 2] and dark[9, 12, 2] > dark[15, 12, 2]
    scene.sky.color = (-1, 0, 0)
    with pytest.raises(pyroclast.SceneError, match="\\[sky\\] color"):
        scene.validate()


def test_multiple_scattering_brightens_a_white_puff():
    text = ("format = 5\n[image]\nwidth = 32\nheight = 32\n[camera]\nposition = [0, 0, 4]\n"
            "[sky]\ncolor = [0.5, 0.5, 0.5]\n[[puff]]\ncenter = [0, 0, -1]\n")
    scene = pyroclast.Scene.from_toml(text)
    assert scene.march.scattering == "single"
    single = scene.render()
    scene.march.scattering = "multiple"
    assert "scattering = 'multiple'" in scene.to_toml()
    multiple = scene.render()
    # White (c = κ = 1) under a uniform sky: every order brings the puff towards the sky's 0.5.
    assert multiple[16, 16, 0] > 1.2 * single[16, 16, 0]
    assert abs(multiple[16, 16, 0] - 0.5 * multiple[16, 16, 3]) < 0.05, "within 10% of the equilibrium"
    scene.march.kappa = 0.5
    with pytest.raises(pyroclast.SceneError, match="exceeds kappa = 0.5"):
        scene.validate()


def test_a_hot_puff_glows_without_light():
    scene = pyroclast.Scene.from_toml("format = 5\n[image]\nwidth = 24\nheight = 24\n[camera]\nposition = [0, 0, 4]\n"
                                      "[[puff]]\ncenter = [0, 0, -1]\ncolor = [0, 0, 0]\n")
    assert scene.puffs[0].temperature is None
    assert scene.render()[..., :3].max() == 0
    scene.puffs[0].temperature = (1000, 6000)
    scene.puffs[0].emission = (0.1, 0, 0)
    assert "temperature = [ 1000.0, 6000.0 ]" in scene.to_toml()
    glow = scene.render()
    assert glow[12, 12, 0] > 0.05 and glow[12, 12, 2] > 0.01
    scene.puffs[0].temperature = (1000, 90000)
    with pytest.raises(pyroclast.SceneError, match="two numbers of kelvin in \\[0, 40000\\]"):
        scene.validate()
    scene.puffs[0].temperature = None
    assert "temperature =" not in scene.to_toml()


def test_points_from_numpy_carry_temperature_and_anisotropy():
    import numpy as np
    scene = pyroclast.Scene.from_toml("format = 5\n")
    scene.add_points(np.array([[0.0, 0, -3], [1, 0, -3]]), temperature=np.array([2500.0, 900.0]),
                     anisotropy=np.array([0.5, -0.2]))
    assert scene.puffs[0].temperature == (2500.0, 2500.0) and scene.puffs[1].anisotropy == -0.2
    with pytest.raises(pyroclast.SceneError, match=r"anisotropy\[0\]: anisotropy must be in \(-1, 1\)"):
        scene.add_points(np.array([[0.0, 0, 0]]), anisotropy=np.array([1.0]))


# The Python class of each table of the scene-key table, and the attributes whose Python name
# differs from the file's.
KEY_CLASSES = {"image": "ImageSettings", "camera": "CameraSettings", "march": "MarchSettings",
               "light": "Light", "sky": "SkySettings", "puff": "Puff", "volume": "Volume",
               "points": "Points"}
PYTHON_NAMES = {("points", "seed"): "seed_offset"}
# Bound by hand, with docs of their own: a file set from Python, a colour or a colour grid.
HAND_BOUND = {("volume", "file"), ("points", "file"), ("volume", "color"), ("points", "seed"), ("image", "ocio_config")}


def test_every_scene_key_is_an_attribute_with_its_doc():
    keys = pyroclast.scene_keys()
    assert {k["table"] for k in keys} >= set(KEY_CLASSES), "every table is listed"
    for k in keys:
        if k["table"] not in KEY_CLASSES:
            continue
        cls = getattr(pyroclast, KEY_CLASSES[k["table"]])
        name = PYTHON_NAMES.get((k["table"], k["name"]), k["name"])
        assert hasattr(cls, name), f"{cls.__name__} has no {name}"
        doc = getattr(cls, name).__doc__ or ""
        if (k["table"], k["name"]) not in HAND_BOUND:
            assert k["doc"] in doc, f"{cls.__name__}.{name}: {doc!r}"


def test_a_key_set_in_python_reads_back_from_its_toml():
    scene = pyroclast.Scene()
    scene.format = pyroclast.SCENE_FORMAT
    scene.lights.append(pyroclast.Light((3, 4, 5)))
    scene.puffs.append(pyroclast.Puff())
    for key, value in [("radius", 0.5), ("anisotropy", 0.3), ("temperature", (900.0, 3500.0)),
                       ("emission", (0.25, 0.5, 0.75)), ("octaves", 3)]:
        setattr(scene.puffs[0], key, value)
    scene.lights[0].falloff = "inverse_square"
    scene.sky.ground = (0.1, 0.2, 0.3)
    scene.march.lighting = "lit"
    scene.march.scattering = "multiple"
    back = pyroclast.Scene.from_toml(scene.to_toml())
    assert repr(back.puffs[0]) == repr(scene.puffs[0])
    assert back.lights[0].falloff == "inverse_square" and back.sky.ground == (0.1, 0.2, 0.3)
    assert back.march.scattering == "multiple"
