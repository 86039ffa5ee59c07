"""Tests for gcm_env.render and rendering through the Gymnasium / PettingZoo envs."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from gcm_env.render import Renderer
from gcm_env.scenario import list_scenarios, load_scenario


@pytest.fixture(scope="module")
def academic():
    return load_scenario("academic", check=False)


def _full(n):
    return np.ones((n, n)) - np.eye(n)


@pytest.mark.parametrize("name", list_scenarios())
def test_rgb_array_shape_dtype_not_blank(name):
    s = load_scenario(name, check=False)
    frame = Renderer(s, width=320, height=240).render(s.start, _full(s.n_robots), title=name)
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.flags.c_contiguous
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10  # more than a blank canvas


def test_frame_follows_the_fleet(academic):
    r = Renderer(academic)
    a = r.render(academic.start, None)
    b = r.render(academic.start, None)
    np.testing.assert_array_equal(a, b)  # the static layer is restored, not accumulated
    moved = academic.start.copy()
    moved[:, 0] += 3.0
    c = r.render(moved, None)
    assert (a != c).any(axis=2).sum() > 500
    np.testing.assert_array_equal(r.render(academic.start, None), a)


def test_links_drawn_and_weighted(academic):
    r = Renderer(academic)
    none = r.render(academic.start, None)
    zero = r.render(academic.start, np.zeros((4, 4)))
    full = r.render(academic.start, _full(4))
    weak = r.render(academic.start, 0.2 * _full(4))
    assert (full != zero).any(axis=2).sum() > 300  # links and the lambda2 text
    assert (full != weak).any()  # colour and width depend on the weight
    assert (zero != none).any()  # lambda2 = 0 printed


def test_side_view_only_for_3d_scenarios(academic):
    s = load_scenario("warehouse", check=False)
    assert set(Renderer(s)._axes) == {"top"}
    assert set(Renderer(academic)._axes) == {"top", "side"}
    assert set(Renderer(academic, views="top")._axes) == {"top"}


def test_set_scenario_switches_background(academic):
    s = load_scenario("warehouse", check=False)
    r = Renderer(academic)
    a = r.render(academic.start, None)
    r.set_scenario(s)
    b = r.render(s.start, None)
    assert (a != b).any()


def test_bad_inputs_raise(academic):
    r = Renderer(academic)
    with pytest.raises(ValueError, match="q has shape"):
        r.render(np.zeros((3, 4)), None)
    with pytest.raises(ValueError, match="adjacency has shape"):
        r.render(academic.start, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="mode"):
        r.render(academic.start, None, mode="ansi")
    with pytest.raises(ValueError, match="views"):
        Renderer(academic, views="front")


def test_human_with_pygame_dummy_display(academic, monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    r = Renderer(academic, human_backend="pygame")
    assert r.render(academic.start, _full(4), mode="human") is None
    assert r.render(academic.start, None, mode="human") is None
    r.close()


def _no_display(monkeypatch):
    for key in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(key, raising=False)


@pytest.mark.parametrize("backend", ["auto", "pygame", "matplotlib"])
def test_human_without_display_warns_and_returns_none(academic, monkeypatch, backend):
    _no_display(monkeypatch)
    r = Renderer(academic, human_backend=backend)
    with pytest.warns(RuntimeWarning, match="no display"):
        assert r.render(academic.start, None, mode="human") is None
    assert r.render(academic.start, None, mode="human") is None  # warned once
    r.close()


def test_missing_pygame_is_named(academic, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pygame(name, *args, **kwargs):
        if name == "pygame":
            raise ImportError("No module named 'pygame'", name="pygame")
        return real_import(name, *args, **kwargs)

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setattr(builtins, "__import__", no_pygame)
    with pytest.raises(ImportError, match="pip install pygame"):
        Renderer(academic, human_backend="pygame").render(academic.start, None, mode="human")


# ----------------------------------------------------------------------------- through the envs


def test_gymnasium_env_rgb_array():
    gym = pytest.importorskip("gymnasium")
    import gcm_env  # noqa: F401

    env = gym.make("gcm_env/Academic-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.dtype == np.uint8
    env.close()


@pytest.mark.skipif(importlib.util.find_spec("moviepy") is None, reason="needs moviepy")
def test_record_video_writes_a_file(tmp_path):
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    import gcm_env  # noqa: F401

    env = gym.make("gcm_env/Academic-v0", render_mode="rgb_array")
    env = RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda ep: ep == 0, disable_logger=True
    )
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(15):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_pettingzoo_render_test(monkeypatch):
    from pettingzoo.test import render_test
    from pettingzoo.utils.conversions import parallel_to_aec

    import gcm_env

    def env_fn(render_mode=None):
        return parallel_to_aec(gcm_env.parallel_env(render_mode=render_mode))

    _no_display(monkeypatch)  # human mode: warns and shows nothing
    with pytest.warns(RuntimeWarning, match="no display"):
        render_test(env_fn)
