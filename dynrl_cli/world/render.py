"""A small RGB picture of the room, the changing wall and the agent (for ``env.render``)."""

from __future__ import annotations

import numpy as np

from dynrl_cli.world.layout import Layout


def render_rgb(layout: Layout, wall: np.ndarray, pos: np.ndarray, radius: float,
               size_px: int = 256) -> np.ndarray:
    """Return an (size_px, size_px, 3) uint8 image: walls black, goal green, agent blue."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    w, h = layout.room.width, layout.room.height
    g = layout.goal
    ax.add_patch(Rectangle((g.x_min, g.y_min), g.x_max - g.x_min, g.y_max - g.y_min,
                           color="#9be39b"))
    for x1, y1, x2, y2 in layout.fixed_segments():
        ax.plot([x1, x2], [y1, y2], color="black", lw=3)
    ax.plot([wall[0], wall[2]], [wall[1], wall[3]], color="#c0392b", lw=3)
    ax.add_patch(Circle((float(pos[0]), float(pos[1])), radius, color="#2c6fbb"))
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_axis_off()
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
    return img
