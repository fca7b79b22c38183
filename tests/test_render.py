"""Rendering: rgb_array frames, human mode (headless), RecordVideo and render_episode files."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)
from crawler_gym.envs.rendering import CrawlerRenderer, render_episode, write_video
from crawler_gym.policies import ConstantSpeedPolicy

ENV_ID = "crawler_gym:CrawlerStep-v0"


def test_rgb_array_frame_has_the_documented_shape_and_content():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0, options={"step_height": 0.15, "start_gap": 0.1})
    for _ in range(40):  # on the ground, in contact, moving
        env.step(np.array([1.0], np.float32))
    frame = env.render()
    assert frame.shape == (400, 640, 3) and frame.dtype == np.uint8
    colours = {tuple(c) for c in frame.reshape(-1, 3)[::7]}
    assert len(colours) > 10 and frame.std() > 20  # not blank
    from crawler_gym.envs import rendering

    # The legend draws the force and contact colours too: look for them outside its box.
    x, y, w, h = env.unwrapped._renderer.legend_rect
    scene = frame.copy()
    scene[y : y + h, x : x + w] = 0
    for colour in (rendering._CONCRETE, rendering._BODY, rendering._TILE, rendering._STICK, rendering._FORCE):
        assert np.any(np.all(scene == colour, axis=-1)), colour  # step, body, floor, contact, force arrows
    small = gym.make(ENV_ID, render_mode="rgb_array", width=320, height=200)
    small.reset(seed=0)
    assert small.render().shape == (200, 320, 3)


def test_force_arrow_legend():
    """The legend sits in the lower-left corner with an arrow of LEGEND_FORCE_N at the drawing's N-to-px scale."""
    from crawler_gym.envs import rendering

    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0, options={"step_height": 0.15, "start_gap": 0.3})  # at rest, far from the step
    frame = env.render()
    r = env.unwrapped._renderer
    x, y, w, h = r.legend_rect
    assert x == 0 and y + h == frame.shape[0] and w > 150
    box = frame[y : y + h, x : x + w]
    for colour in (rendering._FORCE, rendering._STICK, rendering._SLIP, rendering._TEXT):
        assert np.any(np.all(box == colour, axis=-1)), colour
    # The arrow's length: the blue pixels of the legend span 100 N * 1 mm/N * 320 px/m = 32 px.
    cols = np.flatnonzero(np.any(np.all(box == rendering._FORCE, axis=-1), axis=0))
    span = cols.max() - cols.min() + 1
    assert abs(span - rendering._M_PER_N * r.LEGEND_FORCE_N * r.scale) <= 3
    small = gym.make(ENV_ID, render_mode="rgb_array", width=200, height=120)
    small.reset(seed=0)
    small.render()
    assert small.unwrapped._renderer.legend_rect is None  # no room for it


def test_frames_change_as_the_crawler_moves():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=1)
    first = env.render()
    for _ in range(25):
        env.step(np.array([1.0], np.float32))
    assert np.mean(np.any(first != env.render(), axis=-1)) > 0.005


def test_render_without_render_mode_warns_and_returns_none():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        assert env.render() is None


def test_human_mode_runs_headless(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(ENV_ID, render_mode="human", width=160, height=100)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.array([0.5], np.float32))
    assert env.render() is None
    env.close()


def test_renderer_validates_its_arguments():
    with pytest.raises(ValueError, match="render_mode must be"):
        CrawlerRenderer(render_mode="ansi")
    with pytest.raises(ValueError, match="at least 64 x 64"):
        CrawlerRenderer(10, 10)


def test_record_video_writes_an_mp4(tmp_path):
    env = gym.make(ENV_ID, render_mode="rgb_array", max_episode_steps=25, width=320, height=208)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # RecordVideo warns when the folder exists
        env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda ep: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.array([1.0], np.float32))
        done = terminated or truncated
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_render_episode_writes_a_gif(tmp_path):
    path = render_episode(0.12, "baseline", tmp_path / "out", fmt="gif", seed=0, max_steps=30, width=320, height=200)
    assert path.name == "crawler_step_120mm_baseline_seed0.gif" and path.is_file()
    with Image.open(path) as gif:
        assert gif.size == (320, 200) and gif.n_frames == 16  # reset frame + every other of 30 steps at 25 fps


def test_render_episode_with_a_policy_object_as_mp4(tmp_path):
    path = render_episode(0.10, ConstantSpeedPolicy(0.6), tmp_path, fmt="mp4", max_steps=10, width=160, height=96)
    assert path.suffix == ".mp4" and path.stat().st_size > 500


def test_render_episode_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="fmt must be 'gif' or 'mp4'"):
        render_episode(0.1, "baseline", tmp_path, fmt="avi")
    with pytest.raises(ValueError, match="policy must be"):
        render_episode(0.1, 42, tmp_path)
    with pytest.raises(ValueError, match=r"options\['step_height'\] must be in"):
        render_episode(0.9, "baseline", tmp_path)
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "x.gif", 10)
