"""A video of one episode of a saved policy (`bps evaluate RUN_DIR --video FILE.mp4`).

MuJoCo renders off-screen with no display through EGL (`MUJOCO_GL=egl`, the default set here
unless the user chose another backend: osmesa or glfw). Frames are encoded with imageio's
ffmpeg plugin, from the optional `video` extra. Rendering is a software rasterizer on most
machines (about 0.2 s per 320×240 Hopper frame on a busy core), so by default only every k-th
step is drawn, with k chosen to give `fps` frames per second of simulated time.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, NamedTuple

from bps.errors import BPSError
from bps.run import files
from bps.run.load import LoadedRun

GL_BACKENDS = ("egl", "osmesa", "glfw")


class VideoSettings(NamedTuple):
    fps: int = 30
    """Frames per second of the video; every k-th step is drawn so that it plays in real time."""
    width: int = 320
    height: int = 240
    max_steps: int | None = None
    """Stop the episode after this many steps (None: play it to its end)."""
    seed: int = 0
    """Seed of the episode's initial state."""


class VideoResult(NamedTuple):
    path: Path
    frames: int
    steps: int
    ret: float
    """Undiscounted return of the steps played."""


def _require_imageio() -> Any:
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the writer's ffmpeg binary)
    except ImportError as e:
        raise BPSError(
            f"--video needs imageio and imageio-ffmpeg ({e}). Install the extra with "
            "`pip install -e '.[video]'` (or `pip install bps[video]`).") from e
    return imageio


def _largest_framebuffer() -> int | None:
    """The GL driver's largest renderbuffer side in pixels, asked of the context that the
    failed render left current (None where there is none or PyOpenGL cannot ask)."""
    try:
        from OpenGL import GL

        return int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE))
    except Exception:  # no current context, no PyOpenGL: the message goes without the number
        return None


def _render_error(env_id: str, error: BaseException,
                  size: tuple[int, int] | None = None) -> BPSError:
    backend = os.environ.get("MUJOCO_GL", "")
    if size is not None and "framebuffer" in str(error).lower():
        # the GL backend works; the off-screen buffer of this size could not be allocated
        largest = _largest_framebuffer()
        limit = (f" (its largest is {largest}×{largest} pixels)" if largest
                 else " (its maximum framebuffer size, or its memory)")
        return BPSError(
            f"Cannot render {env_id} at {size[0]}×{size[1]} pixels with MUJOCO_GL={backend!r}: "
            f"the size exceeds what the renderer can allocate{limit}; MuJoCo reports "
            f"{type(error).__name__}: {error}. Choose a smaller --width and --height.")
    return BPSError(
        f"Cannot render {env_id} off-screen with MUJOCO_GL={backend!r}: {type(error).__name__}: "
        f"{error}. BPS renders MuJoCo tasks headless with EGL: install an EGL driver (Mesa's "
        "libegl1 provides one), or set MUJOCO_GL to another working backend "
        f"({', '.join(GL_BACKENDS)}; osmesa needs libosmesa6, glfw a display).")


def frame_stride(env: Any, fps: int) -> int:
    """Steps per video frame so that the video plays at simulated speed: render_fps / fps."""
    render_fps = env.metadata.get("render_fps") or fps
    return max(1, round(render_fps / fps))


def record_video(run: LoadedRun, out: Path, settings: VideoSettings | None = None) -> VideoResult:
    """Play one episode of `run.policy` in its own environment and write it to `out` (.mp4)."""
    imageio = _require_imageio()
    settings = settings or VideoSettings()
    if settings.fps < 1 or settings.width < 16 or settings.height < 16:
        raise BPSError(f"Video settings must have fps ≥ 1 and a size of at least 16×16 pixels, got "
                       f"fps={settings.fps}, {settings.width}×{settings.height}.")
    if settings.width % 2 or settings.height % 2:  # yuv420p stores colour per 2×2 block
        raise BPSError(
            f"An MP4 video (H.264 in yuv420p, which every player reads) needs an even width and "
            f"height, got {settings.width}×{settings.height}. Use --width "
            f"{settings.width - settings.width % 2} --height "
            f"{settings.height - settings.height % 2}.")
    if out.suffix.lower() != ".mp4":
        raise BPSError(f"The video is written as MP4: name the file FILE.mp4, got {out}.")
    files.check_regular(out)  # a link or a FIFO in its place is refused, never written through
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless
    env_id = run.env.env_id
    try:  # mujoco reads MUJOCO_GL on import, gymnasium when it draws the first frame
        env = run.make_env(render_mode="rgb_array", width=settings.width, height=settings.height)
    except BPSError as e:
        if isinstance(e.__cause__, TypeError):  # an environment without width/height: not MuJoCo's
            raise BPSError(f"Cannot make {env_id} for rendering (render_mode='rgb_array', width, "
                           f"height): {e} --video renders MuJoCo tasks.") from e
        if e.__cause__ is not None and not isinstance(e.__cause__, BPSError):
            raise _render_error(env_id, e.__cause__) from e  # mujoco's GL setup, on import
        raise
    except Exception as e:  # GL errors come from several libraries and have no common type
        raise _render_error(env_id, e) from e
    try:
        act = run.policy.actor()
        obs, _ = env.reset(seed=settings.seed)
        try:
            first = env.render()
        except Exception as e:
            raise _render_error(env_id, e, (settings.width, settings.height)) from e
        stride = frame_stride(env, settings.fps)
        tmp = out.with_name(f".{out.stem}.tmp.mp4")  # replaces `out` once it is whole
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            tmp.unlink(missing_ok=True)
            writer = imageio.get_writer(tmp, fps=settings.fps, macro_block_size=1)
        except OSError as e:
            raise BPSError(f"Cannot write the video {out}: {e}. Choose a writable path.") from e
        frames, steps, ret = 1, 0, 0.0
        try:
            with writer:
                writer.append_data(first)
                while settings.max_steps is None or steps < settings.max_steps:
                    obs, reward, terminated, truncated, _ = env.step(act(obs))
                    steps, ret = steps + 1, ret + float(reward)
                    if steps % stride == 0:
                        writer.append_data(env.render())
                        frames += 1
                    if terminated or truncated or not math.isfinite(ret):
                        break
            files.check_regular(out)
            os.replace(tmp, out)
        except OSError as e:  # ffmpeg stopped (it prints why), or the disk is full
            detail = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise BPSError(
                f"Cannot encode the video {out} ({settings.width}×{settings.height}, "
                f"{settings.fps} fps): {detail}. {out} was left as it was. Check the free space "
                "there, or try another size.") from e
        finally:
            tmp.unlink(missing_ok=True)
    finally:
        env.close()
    return VideoResult(out, frames, steps, ret)
