"""`render --video`: the gesture as an MP4 or GIF, drawn offscreen.

MuJoCo's renderer (EGL, else OSMesa: whichever `MUJOCO_GL` names or the first that works) draws the
exported model posed at each frame; where neither is available a matplotlib 3-D figure draws the
same geoms as lines and the palm outline. imageio writes the file (MP4 through its ffmpeg plugin).
"""
from __future__ import annotations

import enum
import os
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from controller.errors import UserError
from controller.extras import missing_extra
from controller.physics.scene import HandScene

GL_BACKENDS = ("egl", "osmesa")


class Renderer(enum.Enum):
    AUTO = "auto"
    MUJOCO = "mujoco"
    MATPLOTLIB = "matplotlib"


def mujoco_frames(scene: HandScene, angles: Sequence[Sequence[float]], width: int, height: int) -> Iterator[np.ndarray]:
    mj = scene.mj
    renderer = mj.Renderer(scene.model, height, width)
    try:
        cam = mj.MjvCamera()
        cam.lookat[:] = (0.0, -0.01, 0.09)
        cam.distance, cam.azimuth, cam.elevation = 0.36, 120.0, -20.0     # the palm side, thumb near
        for theta in angles:
            scene.pose(theta)
            renderer.update_scene(scene.data, cam)
            yield renderer.render().copy()
    finally:
        renderer.close()


def matplotlib_frames(scene: HandScene, angles: Sequence[Sequence[float]], width: int,
                      height: int) -> Iterator[np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    try:
        for theta in angles:
            ax.cla()
            for g, (pos, quat) in zip(scene.geoms, scene.pose(theta), strict=True):
                rot = _rot(quat)
                if g.kind == "capsule":
                    a, b = pos - rot[:, 2] * g.size[1], pos + rot[:, 2] * g.size[1]
                    ax.plot(*zip(a, b, strict=True), lw=max(2.0, g.size[0] * 900), color="tab:blue",
                            solid_capstyle="round")
                elif g.kind == "box":
                    corners = [pos + rot @ (np.array(s) * g.size) for s in
                               ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1), (-1, -1, -1))]
                    ax.plot(*zip(*corners, strict=True), color="gray")
                else:
                    ax.scatter(*pos, s=(g.size[0] * 3000) ** 2 / 50, color="tab:orange")
            ax.set_xlim(-0.08, 0.08)
            ax.set_ylim(-0.12, 0.04)
            ax.set_zlim(0.0, 0.18)
            ax.set_box_aspect((1, 1, 1.1))
            ax.view_init(elev=15, azim=-60)
            ax.set_axis_off()
            canvas = fig.canvas
            assert isinstance(canvas, FigureCanvasAgg), "the video frames are drawn with matplotlib's Agg"
            canvas.draw()
            yield np.asarray(canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)


def _rot(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def choose_gl() -> str | None:
    """Set MUJOCO_GL for an offscreen context before MuJoCo picks its GL backend (when its
    gl_context module is first imported); the backend or None."""
    import sys

    if "mujoco.gl_context" in sys.modules:
        return os.environ.get("MUJOCO_GL")
    given = os.environ.get("MUJOCO_GL")
    if given:
        return given
    os.environ["MUJOCO_GL"] = GL_BACKENDS[0]
    return GL_BACKENDS[0]


def frames(scene: HandScene, angles: Sequence[Sequence[float]], width: int, height: int,
           renderer: Renderer) -> tuple[str, Iterator[np.ndarray]]:
    """(what draws, the frames): MuJoCo offscreen when it can open a context, else matplotlib."""
    if renderer is not Renderer.MATPLOTLIB:
        try:
            first = scene.mj.Renderer(scene.model, 16, 16)
            first.close()
            return f"MuJoCo ({os.environ.get('MUJOCO_GL', 'default GL')})", mujoco_frames(scene, angles, width,
                                                                                          height)
        except Exception as err:  # no GL context here (no EGL/OSMesa): the fallback draws instead
            if renderer is Renderer.MUJOCO:
                raise UserError(f"--renderer mujoco: no offscreen OpenGL context ({err}); install EGL or OSMesa "
                                f"(apt-get install libegl1 or libosmesa6) or use --renderer matplotlib") from None
    return "matplotlib 3-D", matplotlib_frames(scene, angles, width, height)


def write_video(path: str, images: Iterator[np.ndarray], fps: float) -> int:
    """Write the frames to `path` (.mp4 or .gif); returns the frame count."""
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise missing_extra("render --video", "imageio", "video") from None
    count = 0
    if path.lower().endswith(".gif"):
        writer: Any = imageio.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)
    else:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise missing_extra("render --video FILE.mp4", "imageio-ffmpeg", "video") from None
        writer = imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                    ffmpeg_log_level="error")
    try:
        for image in images:
            writer.append_data(image)
            count += 1
    finally:
        writer.close()
    return count
