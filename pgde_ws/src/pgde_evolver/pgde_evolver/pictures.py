"""Pictures of bodies for the report and the run's record (no rclpy here).

Drawn with pgde_evaluator's renderer (EvoGym's colours) when it is installed, else as plain
squares in the same colours, so a machine with the evolver alone still draws them.
"""

from __future__ import annotations

import numpy as np

# EvoGym's renderer colours (RGB 0..255) for types 0..4; used only when pgde_evaluator is absent.
_EVOGYM_COLORS = ((255, 255, 255), (38, 38, 38), (191, 191, 191), (253, 142, 62), (109, 175, 214))


def body_image(body, cell: int = 32) -> np.ndarray:
    """RGB image (rows * cell, cols * cell, 3) uint8 of a body grid."""
    try:
        from pgde_evaluator.render import body_image as draw
    except ImportError:
        colors = np.array(_EVOGYM_COLORS, dtype=np.uint8)
        return np.kron(colors[np.asarray(body)], np.ones((cell, cell, 1), np.uint8))
    return draw(body, cell)
