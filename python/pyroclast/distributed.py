"""Frames of a sequence spread over a Dask cluster, one task per frame.

    from dask.distributed import Client
    import pyroclast, pyroclast.distributed

    client = Client("tcp://scheduler:8786")
    scene = pyroclast.Scene.load("scenes/explosion.toml")
    paths = pyroclast.distributed.render_frames(scene, range(1, 25), "out/explosion.####.exr", client)

or from a shell (with no --scheduler, a LocalCluster on this machine):

    python -m pyroclast.distributed scenes/explosion.toml -o out/explosion.####.exr --frames 1-24 \\
        --scheduler tcp://scheduler:8786

Each frame is written by its task atomically (a hidden temporary file, then a rename), so a
worker that dies mid-frame leaves no partial file, and Dask runs the frame again elsewhere. The
files are the bytes a local `pyroclast render` writes: every worker computes the same bits
whatever its SIMD unit or core count. Every worker must see the output folder (and any
[[volume]] files) at the same path, as on a render farm's shared storage.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import uuid
from typing import Iterable, Optional, Sequence

import pyroclast


def _render_frame(
    scene_toml: str,
    volume_paths: Sequence[str],
    points_paths: Sequence[str],
    frame: int,
    pattern: str,
    threads: int,
    alpha: bool,
    skip_existing: bool,
    die_at: Optional[tuple],
) -> str:
    """One task: the scene from its text, one frame rendered and written, its path returned."""
    scene = pyroclast.Scene.from_toml(scene_toml)
    for volume, path in zip(scene.volumes, volume_paths):
        volume.file = path
    for points, path in zip(scene.points, points_paths):
        points.path = path  # `file` stays as written: the image's metadata is the local render's
    progress = None
    if die_at is not None and die_at[0] == frame and not os.path.exists(die_at[1]):
        # The tests' hook: this worker process dies half way through this frame, once.
        pathlib.Path(die_at[1]).touch()

        def progress(frame: int, index: int, count: int, fraction: float) -> None:
            if fraction >= 0.5:
                os._exit(17)

    # The command line's own pipeline: the same checks, skip, metadata and bytes.
    report = pyroclast.render_to_file(
        scene, pattern, frames=[frame], threads=threads, alpha=alpha, skip_existing=skip_existing, progress=progress
    )
    (result,) = report["frames"]
    if result["status"] == "failed":
        raise RuntimeError(f"frame {frame}: {result['error']}")
    return str(result["output"])


def render_frames(
    scene: pyroclast.Scene,
    frames: Iterable[int],
    pattern: str,
    client,
    *,
    threads: int = 0,
    alpha: bool = False,
    skip_existing: bool = False,
    _die_at: Optional[tuple] = None,
) -> list:
    """Renders `frames` of `scene` on the Dask `client`'s cluster, one task per frame, to
    `pattern` (its last run of # takes the zero-padded frame number); returns the paths in the
    order of `frames`. Frames outside the scene's [animation] range are left out, as the command
    line does. A failed frame raises its error here once Dask gives up on it (after its retries).
    `threads`: threads per frame on its worker (0: all its cores). `alpha`: straight-alpha PNGs.
    `skip_existing`: leave frames whose file exists (a retried chunk)."""
    start, end = scene.frames
    frames = [f for f in frames if start <= f <= end]
    if len(frames) > 1 and "#" not in pattern:
        raise ValueError(f"{pattern}: {len(frames)} frames need a # run for the frame number, as in out.####.exr")
    scene.validate()
    text = scene.to_toml()
    volumes = [v.path for v in scene.volumes]
    points = [p.path for p in scene.points]
    batch = uuid.uuid4().hex[:8]
    futures = [
        client.submit(
            _render_frame,
            text,
            volumes,
            points,
            f,
            str(pattern),
            threads,
            alpha,
            skip_existing,
            _die_at,
            key=f"pyroclast-frame-{f}-{batch}",
            pure=False,
        )
        for f in frames
    ]
    return client.gather(futures)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pyroclast.distributed", description="Render a sequence on a Dask cluster, one task per frame"
    )
    parser.add_argument("scene", help="scene file (TOML)")
    parser.add_argument("-o", "--output", required=True, help="output pattern, e.g. out.####.exr")
    parser.add_argument("--frames", help="frames like 1-48, 1-100:4 or 1,5,10-12 (default: the scene's range)")
    parser.add_argument("--scheduler", help="address of a Dask scheduler, e.g. tcp://host:8786 (default: a LocalCluster)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster (default 2)")
    parser.add_argument("--threads", type=int, default=0, help="threads per frame (0: all of a worker's cores)")
    parser.add_argument("--set", action="append", default=[], dest="overrides", help="override a scene key, as the command line")
    parser.add_argument("--alpha", action="store_true", help="PNGs with straight alpha")
    parser.add_argument("--skip-existing", action="store_true", help="skip frames whose file exists")
    args = parser.parse_args(argv)

    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print(
            "pyroclast: error: python -m pyroclast.distributed needs Dask: pip install 'dask[distributed]'",
            file=sys.stderr,
        )
        return 2

    try:
        scene = pyroclast.Scene.load(args.scene, overrides=args.overrides)
        frames = pyroclast.parse_frames(args.frames) if args.frames else list(range(scene.frames[0], scene.frames[1] + 1))
    except ValueError as e:
        print(f"pyroclast: error: {e}", file=sys.stderr)
        return 2
    cluster = None
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True)
        client = Client(cluster)
    try:
        paths = render_frames(
            scene, frames, args.output, client, threads=args.threads, alpha=args.alpha, skip_existing=args.skip_existing
        )
    except ValueError as e:
        print(f"pyroclast: error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # a frame that failed on every try
        print(f"pyroclast: error: {e}", file=sys.stderr)
        return 1
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    print(f"{len(paths)} frames -> {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
