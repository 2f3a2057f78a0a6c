"""Frames over a real Dask cluster: a LocalCluster of two worker processes on this machine."""

import pathlib
import subprocess

import pytest

import pyroclast

distributed = pytest.importorskip("dask.distributed")
import pyroclast.distributed  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
CLI = ROOT / "build" / "pyroclast"
SCENE = ROOT / "scenes" / "explosion.toml"
SMALL = ["image.width=40", "image.height=40", "march.step=0.05"]


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as c:
            yield c


def local_frames(tmp_path, frames):
    """The same frames from the command line, on this process."""
    if not CLI.exists():
        pytest.skip("build/pyroclast not built")
    args = [a for o in SMALL for a in ("--set", o)]
    subprocess.run(
        [CLI, "render", SCENE, "-o", tmp_path / "local.####.exr", "--frames", frames, "-q", *args], check=True
    )


def test_frames_are_the_bytes_of_a_local_render_even_when_a_worker_dies(client, tmp_path):
    scene = pyroclast.Scene.load(SCENE, overrides=SMALL)
    marker = tmp_path / "died"
    paths = pyroclast.distributed.render_frames(
        scene, [1, 2, 3, 4, 5], str(tmp_path / "farm.####.exr"), client, _die_at=(3, str(marker))
    )
    assert marker.exists(), "the worker rendering frame 3 died half way through it"
    assert [pathlib.Path(p).name for p in paths] == [f"farm.{f:04d}.exr" for f in range(1, 6)]
    local_frames(tmp_path, "1-5")
    for f in range(1, 6):
        farm = (tmp_path / f"farm.{f:04d}.exr").read_bytes()
        assert farm == (tmp_path / f"local.{f:04d}.exr").read_bytes(), f"frame {f} differs from the local render"
    assert not list(tmp_path.glob(".*.tmp")), "the dead worker left no partial file"


def test_frames_outside_the_range_are_left_out_and_existing_ones_skipped(client, tmp_path):
    scene = pyroclast.Scene.load(SCENE, overrides=SMALL)
    first = pyroclast.distributed.render_frames(scene, [23, 24, 25, 26], str(tmp_path / "f.####.png"), client)
    assert [pathlib.Path(p).name for p in first] == ["f.0023.png", "f.0024.png"]
    before = (tmp_path / "f.0024.png").stat().st_mtime_ns
    again = pyroclast.distributed.render_frames(scene, [24], str(tmp_path / "f.####.png"), client, skip_existing=True)
    assert again == first[1:] and (tmp_path / "f.0024.png").stat().st_mtime_ns == before


def test_a_sequence_needs_a_frame_field(client, tmp_path):
    scene = pyroclast.Scene.load(SCENE, overrides=SMALL)
    with pytest.raises(ValueError, match="# run"):
        pyroclast.distributed.render_frames(scene, [1, 2], str(tmp_path / "f.exr"), client)


def test_the_shell_command_renders_on_a_local_cluster(tmp_path):
    venv_python = pathlib.Path(__import__("sys").executable)
    args = [a for o in SMALL for a in ("--set", o)]
    result = subprocess.run(
        [venv_python, "-m", "pyroclast.distributed", SCENE, "-o", tmp_path / "sh.####.exr", "--frames", "1-2", *args],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "sh.0001.exr").exists() and (tmp_path / "sh.0002.exr").exists()
    bad = subprocess.run(
        [venv_python, "-m", "pyroclast.distributed", SCENE, "-o", tmp_path / "x.####.exr", "--frames", "4-1"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--frames" in bad.stderr


def test_points_frames_find_their_files_on_the_workers(client, tmp_path, monkeypatch):
    # A [[points]] entry's per-frame files, found from the scene's folder however the workers'
    # current folders lie, to the bytes of the command line's frames.
    folder = tmp_path / "shot"
    folder.mkdir()
    for f, n in ((1, 3), (2, 5)):
        rows = "\n".join(f"{0.5 * (i - n / 2):.3f},{0.1 * i:.3f},0,0.4" for i in range(n))
        (folder / f"burst.{f:04d}.csv").write_text("x,y,z,radius\n" + rows + "\n")
    (folder / "burst.toml").write_text(
        'format = 4\n[animation]\nstart = 1\nend = 2\n[image]\nwidth = 32\nheight = 24\n'
        '[camera]\nposition = [0, 0, 5]\n[march]\nstep = 0.05\n[[light]]\nposition = [3, 4, 3]\n'
        '[[points]]\nfile = "burst.####.csv"\n'
    )
    monkeypatch.chdir(tmp_path)
    scene = pyroclast.Scene.load(folder / "burst.toml")
    assert scene.points[0].path.endswith("shot/burst.####.csv")
    paths = pyroclast.distributed.render_frames(scene, [1, 2], str(tmp_path / "farm.####.exr"), client)
    assert len(paths) == 2
    if not CLI.exists():
        pytest.skip("build/pyroclast not built")
    subprocess.run([CLI, "render", folder / "burst.toml", "-o", tmp_path / "local.####.exr", "--frames", "1-2", "-q"],
                   check=True)
    for f in (1, 2):
        assert (tmp_path / f"farm.{f:04d}.exr").read_bytes() == (tmp_path / f"local.{f:04d}.exr").read_bytes()
