"""bps evaluate --video: a headless MuJoCo video of a saved policy, frame for frame its episode."""

import os
import subprocess
import sys

import numpy as np
import pytest

import bps
from bps.errors import BPSError
from bps.run.video import VideoSettings, frame_stride, record_video

imageio = pytest.importorskip("imageio.v2")
pytest.importorskip("imageio_ffmpeg")

EGL_PROBE = ("import os; os.environ['MUJOCO_GL'] = 'egl'\n"
             "from mujoco.egl import GLContext\nGLContext(8, 8).make_current()")


@pytest.fixture(scope="module")
def egl():
    probe = subprocess.run([sys.executable, "-c", EGL_PROBE], capture_output=True, timeout=120)
    if probe.returncode != 0:
        pytest.skip(f"no EGL on this machine: {probe.stderr.decode()[-300:]}")
    os.environ.setdefault("MUJOCO_GL", "egl")


def test_the_video_shows_the_policy_s_episode(finished_run, tmp_path, egl):
    run = bps.load_run(finished_run)
    settings = VideoSettings(fps=25, width=160, height=128, max_steps=6, seed=2)
    result = record_video(run, tmp_path / "v.mp4", settings)
    # an independent replay: the same env, seed and policy, rendered frame by frame
    env = run.make_env(render_mode="rgb_array", width=160, height=128)
    obs, _ = env.reset(seed=2)
    stride = frame_stride(env, 25)
    frames, ret = [env.render()], 0.0
    for t in range(1, 7):
        obs, reward, terminated, truncated, _ = env.step(run.policy(obs))
        ret += reward
        if t % stride == 0:
            frames.append(env.render())
    video = list(imageio.get_reader(tmp_path / "v.mp4").iter_data())
    assert (result.steps, result.frames, len(video)) == (6, len(frames), len(frames))
    assert result.ret == pytest.approx(ret)
    assert video[0].shape == (128, 160, 3)
    for got, want in zip(video, frames, strict=True):  # lossy H.264: close, not equal
        assert np.abs(got.astype(float) - want).mean() < 4.0
    assert frames[0].std() > 10  # a scene was drawn, not a blank frame


def test_bps_evaluate_video_from_the_command_line(finished_run, tmp_path, egl):
    out = tmp_path / "cli.mp4"
    result = subprocess.run([sys.executable, "-m", "bps", "evaluate", str(finished_run), "--video",
                             str(out), "--video-steps", "3", "--policy", "final"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "of 3 steps of the final policy" in result.stdout
    assert len(list(imageio.get_reader(out).iter_data())) >= 2


def test_no_working_gl_backend_is_a_clear_error(finished_run, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "no-such-backend"}
    result = subprocess.run([sys.executable, "-m", "bps", "evaluate", str(finished_run), "--video",
                             str(tmp_path / "v.mp4"), "--video-steps", "2"],
                            capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 1
    assert result.stderr.startswith("error: Cannot render InvertedPendulum-v5")
    assert "MUJOCO_GL" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "v.mp4").exists()


def test_a_missing_extra_and_bad_settings_are_clear_errors(finished_run, tmp_path, monkeypatch):
    run = bps.load_run(finished_run)
    with pytest.raises(BPSError, match=r"FILE\.mp4"):
        record_video(run, tmp_path / "v.gif")
    with pytest.raises(BPSError, match="fps ≥ 1"):
        record_video(run, tmp_path / "v.mp4", VideoSettings(fps=0))
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(BPSError, match=r"pip install -e '\.\[video\]'"):
        record_video(run, tmp_path / "v.mp4")


def test_an_environment_that_cannot_render_is_named(tmp_path, monkeypatch):
    import json

    import numpy as np

    from bps.config import to_jsonable
    from bps.configure import make_config
    from bps.policies import LinearPolicy, Normalizer
    from bps.run.records import write_config

    config = make_config("ars", "tests.fixtures.nan_env:NanEnv")  # takes no width or height
    folder = tmp_path / "r"
    folder.mkdir()
    write_config(folder, config)
    LinearPolicy(np.zeros(3), Normalizer.identity(3), np.array([-1.0]), np.array([1.0])).save(
        folder / "best_policy.npz", env=json.dumps(to_jsonable(config.env)))
    run = bps.load_run(folder, trust_env_entry_point=True)
    with pytest.raises(BPSError, match="Cannot make tests.fixtures.nan_env:NanEnv for rendering"):
        record_video(run, tmp_path / "v.mp4")


def test_an_odd_size_is_refused_before_anything_is_written(finished_run, tmp_path):
    out = tmp_path / "v.mp4"
    out.write_bytes(b"an older video")
    with pytest.raises(BPSError, match="needs an even width and height, got 641×240. Use "
                                       "--width 640 --height 240"):
        record_video(bps.load_run(finished_run), out, VideoSettings(width=641, max_steps=2))
    assert out.read_bytes() == b"an older video"


def test_a_failing_encoder_leaves_the_existing_video_and_no_temporary_file(
        finished_run, tmp_path, egl, monkeypatch):
    out = tmp_path / "v.mp4"
    out.write_bytes(b"an older video")
    real = imageio.get_writer

    def writer_that_fails(*args, **kwargs):
        writer = real(*args, **kwargs)

        def append_data(frame):
            raise OSError("[Errno 32] Broken pipe\n\nFFMPEG COMMAND: ...")

        writer.append_data = append_data
        return writer

    monkeypatch.setattr(imageio, "get_writer", writer_that_fails)
    with pytest.raises(BPSError, match=f"Cannot encode the video {out} .*Broken pipe. {out} was "
                                       "left as it was"):
        record_video(bps.load_run(finished_run), out, VideoSettings(max_steps=2))
    assert out.read_bytes() == b"an older video"
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]


def test_a_size_beyond_the_renderer_s_framebuffer_says_so_not_to_install_egl(
        finished_run, tmp_path, egl):
    with pytest.raises(BPSError) as error:
        record_video(bps.load_run(finished_run), tmp_path / "v.mp4",
                     VideoSettings(width=20000, height=20000, max_steps=1))
    message = str(error.value)
    assert "20000×20000" in message and "exceeds what the renderer can allocate" in message
    assert "--width" in message and "install" not in message
    assert not (tmp_path / "v.mp4").exists()
