"""Pyroclast: a volume renderer for procedural pyroclastic puffs.

    import pyroclast
    scene = pyroclast.Scene.load("scenes/demo.toml")
    scene.puffs[0].radius = 1.2          # entries indexed from 0 (the command line's --set from 1)
    rgba = scene.render(threads=0)       # float32 (height, width, 4), premultiplied linear RGBA
    pyroclast.write_image("demo.exr", rgba)
"""

from ._pyroclast import (
    SCENE_FORMAT,
    CameraSettings,
    Cancelled,
    ImageError,
    ImageSettings,
    Light,
    LightList,
    MarchSettings,
    OutputError,
    Points,
    PointsList,
    Puff,
    PuffList,
    Scene,
    SceneError,
    SkySettings,
    Volume,
    VolumeList,
    __version__,
    frame_path,
    parse_frames,
    read_image,
    render_flipbook,
    render_to_file,
    scene_keys,
    simd_target,
    write_image,
)

__all__ = [
    "SCENE_FORMAT",
    "CameraSettings",
    "Cancelled",
    "ImageError",
    "ImageSettings",
    "Light",
    "LightList",
    "MarchSettings",
    "OutputError",
    "Points",
    "PointsList",
    "Puff",
    "PuffList",
    "Scene",
    "SceneError",
    "SkySettings",
    "Volume",
    "VolumeList",
    "__version__",
    "frame_path",
    "parse_frames",
    "read_image",
    "render_flipbook",
    "render_to_file",
    "scene_keys",
    "simd_target",
    "write_image",
]
