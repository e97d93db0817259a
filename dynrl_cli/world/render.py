"""Drawing the room: one function for the environment's picture and the paper's figures.

:func:`draw_room` draws a layout on a Matplotlib axes (goal area, fixed walls, the
changing wall, optionally the state grid, the start and the agent); the caller chooses
the look through style mappings. :func:`render_rgb` is ``env.render``'s small RGB
picture made with it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from dynrl_cli.world.layout import GoalArea, Layout

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: The picture's look (``env.render``): walls black, changing wall red, goal green, agent blue.
PICTURE: dict[str, Mapping[str, Any]] = {
    "goal": {"color": "#9be39b"},
    "wall": {"color": "black", "lw": 3},
    "changing_wall": {"color": "#c0392b", "lw": 3},
    "agent": {"color": "#2c6fbb"},
}


def draw_room(ax: Axes, layout: Layout, *, wall: np.ndarray | None = None,
              goal: GoalArea | None = None, agent: np.ndarray | None = None,
              radius: float = 25.0, grid: bool = False, start: bool = False,
              styles: Mapping[str, Mapping[str, Any]] = PICTURE) -> Axes:
    """Draw ``layout`` on ``ax`` and return it; the limits are the room's.

    Args:
        wall: the changing wall (x1, y1, x2, y2) to draw (None: none).
        goal: the goal area to draw (default: the layout's first one).
        agent: the agent centre (x, y), drawn as a disc of ``radius`` mm.
        grid: draw the state grid (one line collection, style ``"grid"``).
        start: mark the start point (style ``"start"``).
        styles: Matplotlib keyword arguments by part: ``"goal"`` (a Rectangle),
            ``"wall"`` and ``"changing_wall"`` (lines), ``"agent"`` (a Circle),
            ``"grid"`` (a LineCollection), ``"start"`` (a marker line); a part missing
            from ``styles`` takes :data:`PICTURE`'s (grid and start: light grey lines, a
            black star).
    """
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Rectangle

    def look(part: str, default: Mapping[str, Any]) -> dict[str, Any]:
        return dict(styles.get(part, PICTURE.get(part, default)))

    w, h = layout.room.width, layout.room.height
    if grid:
        cw, ch = layout.cell_size()
        segs = [[(i * cw, 0.0), (i * cw, h)] for i in range(1, layout.grid.nx)]
        segs += [[(0.0, j * ch), (w, j * ch)] for j in range(1, layout.grid.ny)]
        ax.add_collection(LineCollection(segs, **look("grid", {"colors": "0.88",
                                                               "linewidths": 0.5})))
    g = goal if goal is not None else layout.goal
    ax.add_patch(Rectangle((g.x_min, g.y_min), g.x_max - g.x_min, g.y_max - g.y_min,
                           **look("goal", {})))
    for x1, y1, x2, y2 in layout.fixed_segments():
        ax.plot([x1, x2], [y1, y2], **look("wall", {}))
    if wall is not None:
        ax.plot([wall[0], wall[2]], [wall[1], wall[3]], **look("changing_wall", {}))
    if start:
        ax.plot(*layout.start, **look("start", {"marker": "*", "color": "black",
                                                "linestyle": "none"}))
    if agent is not None:
        ax.add_patch(Circle((float(agent[0]), float(agent[1])), radius, **look("agent", {})))
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    return ax


def render_rgb(layout: Layout, wall: np.ndarray, pos: np.ndarray, radius: float,
               size_px: int = 256, goal: GoalArea | None = None) -> np.ndarray:
    """Return an (size_px, size_px, 3) uint8 image: walls black, goal green, agent blue."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    draw_room(ax, layout, wall=wall, goal=goal, agent=pos, radius=radius)
    ax.set_axis_off()
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
    return img


class HumanWindow:
    """A pygame window for ``render_mode="human"``: shows RGB frames at most ``fps`` a second.

    Needs pygame (``pip install ".[render]"`` from a clone, or ``pip install pygame-ce``);
    without a display, set ``SDL_VIDEODRIVER=dummy``.
    """

    def __init__(self, fps: int = 10) -> None:
        try:
            import pygame
        except ImportError:
            raise ImportError('render_mode="human" needs pygame: pip install pygame-ce '
                              '(or, from a clone of dynrl, pip install ".[render]")') from None
        self._pg = pygame
        pygame.init()
        pygame.display.init()
        self.fps = fps
        self.screen: Any = None
        self.clock = pygame.time.Clock()

    def show(self, img: np.ndarray) -> None:
        pg = self._pg
        h, w = img.shape[:2]
        if self.screen is None:
            self.screen = pg.display.set_mode((w, h))
            pg.display.set_caption("dynrl")
        surf = pg.surfarray.make_surface(np.ascontiguousarray(img.swapaxes(0, 1)))
        self.screen.blit(surf, (0, 0))
        pg.event.pump()
        pg.display.flip()
        self.clock.tick(self.fps)

    def close(self) -> None:
        self._pg.display.quit()
