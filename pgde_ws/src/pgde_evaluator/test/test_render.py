"""Headless rendering: rgb_array frames, episode GIF, body PNG."""

import gymnasium
import numpy as np
from PIL import Image

import pgde_evaluator.tasks  # noqa: F401  (registers the envs)
from pgde_core import SPEED_BOT, H_ACT, V_ACT
from pgde_evaluator.render import COLORS, body_image, save_body_png, save_episode_gif


def test_rgb_array_frame_shows_robot_colours():
    env = gymnasium.make('pgde/Walker-v0', body=np.array(SPEED_BOT), render_mode='rgb_array')
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert COLORS[H_ACT] in colours                       # speed_bot's actuators are drawn


def test_gif_of_an_episode(tmp_path):
    env = gymnasium.make('pgde/Pusher-v0', body=np.array(SPEED_BOT), render_mode='rgb_array')
    ret = save_episode_gif(env, tmp_path / 'ep.gif', max_steps=40, every=10)
    gif = Image.open(tmp_path / 'ep.gif')
    assert gif.n_frames == 5 and np.isfinite(ret)


def test_body_png_colours_per_voxel(tmp_path):
    body = np.array([[3, 4], [0, 3]])
    save_body_png(body, tmp_path / 'b.png', cell=10)
    img = np.asarray(Image.open(tmp_path / 'b.png').convert('RGB'))
    assert img.shape == (20, 20, 3)
    assert tuple(img[5, 5]) == COLORS[H_ACT] and tuple(img[5, 15]) == COLORS[V_ACT]
    assert tuple(img[15, 5]) == (255, 255, 255)
    np.testing.assert_array_equal(body_image(body, 10), img)
