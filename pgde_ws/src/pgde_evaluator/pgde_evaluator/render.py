"""Headless drawing with numpy/Pillow: env frames (render_mode='rgb_array'), episode GIFs, body PNGs.

Colours per voxel type follow EvoGym's renderer: rigid black, soft grey, horizontal actuator orange,
vertical actuator blue; fixed terrain dark grey.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from PIL import Image, ImageDraw

from pgde_core import EMPTY, H_ACT, RIGID, SOFT, V_ACT, check_valid

from .sim import VOXEL

COLORS = {EMPTY: (255, 255, 255), RIGID: (38, 38, 38), SOFT: (191, 191, 191), H_ACT: (253, 142, 62),
          V_ACT: (109, 175, 214)}
FIXED_COLOR = (90, 90, 90)
BACKGROUND = (255, 255, 255)
OUTLINE = (0, 0, 0)

FRAME_SIZE = (640, 320)     # pixels
PIXELS_PER_VOXEL = 16


def render_frame(env, size: tuple = FRAME_SIZE, px: int = PIXELS_PER_VOXEL) -> np.ndarray:
    """An (H, W, 3) uint8 image of ``env`` (a pgde_evaluator task env), camera on the robot."""
    env = getattr(env, 'unwrapped', env)
    world, scene = env.world, env.sim
    width, height = size
    scale = px / VOXEL
    cx = float(env.com()[0])
    # robot centred horizontally, its centre of mass at a third of the frame's height
    x_left = cx - width / 2 / scale
    y_bottom = float(env.com()[1]) - height / 3 / scale

    def to_px(points):
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return [(float((x - x_left) * scale), float(height - (y - y_bottom) * scale)) for x, y in p]

    img = Image.new('RGB', (width, height), BACKGROUND)
    draw = ImageDraw.Draw(img)
    fixed = world.fixed()
    for y, x in zip(*np.nonzero(fixed)):
        x0, y0 = x * VOXEL, y * VOXEL
        draw.polygon(to_px([(x0, y0), (x0 + VOXEL, y0), (x0 + VOXEL, y0 + VOXEL), (x0, y0 + VOXEL)]),
                     fill=FIXED_COLOR)
    for soft in scene.objects:
        _draw_mesh(draw, scene.mesh_points(soft), soft.mesh, to_px)
    for obj in scene.rigid:
        w, h = obj.size
        c, s = math.cos(obj.body.angle), math.sin(obj.body.angle)
        corners = [(sx * w / 2, sy * h / 2) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        bx, by = obj.body.position
        draw.polygon(to_px([(bx + c * u - s * v, by + s * u + c * v) for u, v in corners]),
                     fill=COLORS[RIGID], outline=OUTLINE)
    _draw_mesh(draw, scene.mesh_points(scene.robot), scene.robot.mesh, to_px)
    return np.asarray(img)


def _draw_mesh(draw, points, mesh, to_px):
    for quad, t in zip(mesh.voxels, mesh.voxel_types):
        draw.polygon(to_px(points[quad]), fill=COLORS[int(t)], outline=OUTLINE)


def save_episode_gif(env, path, policy: Optional[Callable] = None, max_steps: Optional[int] = None,
                     every: int = 4, seed: int = 0) -> float:
    """Run one episode of ``env`` (made with render_mode='rgb_array') and write every ``every``-th frame
    to the GIF ``path``.  ``policy(obs) -> action``; random actions (seeded) when None.  Returns the
    episode's return."""
    if env.render_mode != 'rgb_array':
        raise ValueError('save_episode_gif needs an env made with render_mode="rgb_array"')
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    frames, total, step = [env.render()], 0.0, 0
    while max_steps is None or step < max_steps:
        action = policy(obs) if policy is not None else env.action_space.sample()
        obs, reward, terminated, truncated, _ = env.step(action)
        total += reward
        step += 1
        if step % every == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    dt = 1000.0 / env.metadata.get('render_fps', 50) * every
    images = [Image.fromarray(f) for f in frames]
    images[0].save(Path(path), save_all=True, append_images=images[1:], duration=max(20, int(dt)), loop=0)
    return total


def body_image(body, cell: int = 32) -> np.ndarray:
    """An image of a body grid, one ``cell``-pixel square per voxel in EvoGym's colours."""
    body = check_valid(body)
    rows, cols = body.shape
    img = Image.new('RGB', (cols * cell, rows * cell), BACKGROUND)
    draw = ImageDraw.Draw(img)
    for r in range(rows):
        for c in range(cols):
            if body[r, c] != EMPTY:
                draw.rectangle([c * cell, r * cell, (c + 1) * cell - 1, (r + 1) * cell - 1],
                               fill=COLORS[int(body[r, c])], outline=OUTLINE)
    return np.asarray(img)


def save_body_png(body, path, cell: int = 32) -> None:
    """Write a PNG of a body's grid (see :func:`body_image`)."""
    Image.fromarray(body_image(body, cell)).save(Path(path))
