"""``dynrl animate``: a GIF (or MP4) of one run as its episodes pass.

One frame per chosen episode: the room with the changing wall where it is in that
episode, the agent's greedy path (argmax of its Q-table after that episode, no heading
noise) and one behaviour path (an episode drawn from its Boltzmann policy with the
run's heading noise, from a generator seeded by the run's seed and the episode), and
the episode's recorded steps and detections. The run is computed again, in memory, with
its Q-table saved after each frame's episode: records depend only on the config and the
seed, so for a results folder it is the run stored there (checked: the recomputed steps
must equal the stored ones).
"""

from __future__ import annotations

import inspect
import shutil
import subprocess
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from dynrl_cli.config import RunConfig
    from dynrl_cli.world.layout import Layout

#: The figure's size in pixels (width, height) and where the room's axes sit in it, as a
#: fraction of the figure (left, bottom, width, height): the rest is the caption.
SIZE_PX = (400, 440)
ROOM_BOX = (0.02, 0.02, 0.96, 0.96 * 400 / 440)
GREEDY: dict[str, Any] = {"color": "#1f5fbf", "lw": 2.0}
BEHAVIOUR: dict[str, Any] = {"color": "#f39c12", "lw": 0.8, "alpha": 0.8}
#: Steps drawn of one path at most (an early episode can wander for thousands).
PATH_STEPS = 3000


class AnimateError(ValueError):
    """Bad input to :func:`animate` (an output name it cannot write, no run to show)."""


@dataclass
class Animation:
    """What :func:`animate` wrote."""

    out: Path
    episodes: list[int]
    wall_x: list[float]
    seed: int
    config_name: str
    frames: int = 0
    stored_check: str = ""
    notes: list[str] = field(default_factory=list)


def frame_episodes(episodes: int, start: int, duration: int, frames: int) -> list[int]:
    """About ``frames`` episodes to show: spread over the run, a third of them within the
    change (from its start to its end, when it happens within the run)."""
    last = episodes - 1
    n_change = frames // 3 if 0 <= start <= last else 0
    spread = np.linspace(0, last, max(2, frames - n_change)).round().astype(int)
    change = np.linspace(start, min(last, start + max(duration, 1)), n_change).round().astype(int)
    return sorted({int(e) for e in np.concatenate([spread, change]) if 0 <= e <= last})


def pixel(x_mm: float, y_mm: float, layout: Layout) -> tuple[int, int]:
    """The (column, row) pixel of a room point in a frame."""
    w_px, h_px = SIZE_PX
    left, bottom, width, height = ROOM_BOX
    col = (left + width * x_mm / layout.room.width) * w_px
    row = (1.0 - (bottom + height * y_mm / layout.room.height)) * h_px
    return int(round(col)), int(round(row))


def _load(source: str | Path, overrides: Sequence[str], seed: int | None
          ) -> tuple[RunConfig, Path, Path | None]:
    """The run config to animate, its base folder and the stored run file (results)."""
    from dynrl_cli import packaged
    from dynrl_cli.api import load_config
    from dynrl_cli.config import ConfigError, is_sweep

    p = Path(source)
    if p.is_dir():
        from dynrl_cli.experiment import store

        files = sorted((p / "runs").glob("*.parquet"))
        if not files:
            raise AnimateError(f"{p}: no finished run in {p / 'runs'} (a results folder of dynrl run or sweep)")
        for f in files:
            cfg_d = store.read_run_config(f)
            if cfg_d is not None and (seed is None or seed in cfg_d.get("seeds", [])):
                cfg, base = load_config(cfg_d, overrides)
                return cfg, base, f
        raise AnimateError(f"{p}: no run of seed {seed} (seeds: see {p / 'runs'})")
    path = packaged.find(source)
    if path.is_file() and is_sweep(path):
        raise ConfigError(f"{path} is a sweep; animate one run config (e.g. its base) or a results folder")
    cfg, base = load_config(path, overrides, allow_empty=False)
    return cfg, base, None


def _env_kwargs(cfg: RunConfig, layout_path: Path) -> dict[str, Any]:
    """The env's keyword arguments for ``cfg`` (only those its constructor takes)."""
    from dynrl_cli.env import DynamicPathPlanningEnv

    w, ch = cfg.world, cfg.change
    want = {"layout": layout_path, "change_start_episode": ch.start_episode,
            "change_duration_episodes": ch.duration_episodes, "change_kind": ch.kind,
            "change_hold_episodes": ch.hold_episodes, "max_steps": min(cfg.max_steps, PATH_STEPS),
            "step_mm": w.step_mm, "agent_radius_mm": w.agent_radius_mm}
    accepted = inspect.signature(DynamicPathPlanningEnv.__init__).parameters
    return {k: v for k, v in want.items() if k in accepted and v is not None}


def _path(env: Any, q: np.ndarray, episode: int, rng: np.random.Generator | None, tau: float,
          seed: int) -> np.ndarray:
    """One episode's centre positions, greedy (``rng`` None) or Boltzmann at ``tau``."""
    from dynrl_cli.agents.qlearning import boltzmann_probs

    obs, info = env.reset(seed=seed, options={"episode": episode})
    xy = [obs]
    for _ in range(PATH_STEPS):
        row = np.asarray(q[info["state"]], dtype=np.float64)
        a = int(np.argmax(row)) if rng is None else int(rng.choice(row.size, p=boltzmann_probs(row, tau)))
        obs, _r, terminated, truncated, info = env.step(a)
        xy.append(obs)
        if terminated or truncated:
            break
    return np.array(xy)


def _frame(layout: Layout, wall: np.ndarray, greedy: np.ndarray, behaviour: np.ndarray, caption: str,
           radius: float) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from dynrl_cli.world.render import draw_room

    fig = Figure(figsize=(SIZE_PX[0] / 100, SIZE_PX[1] / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes(ROOM_BOX)
    draw_room(ax, layout, wall=wall, start=True)
    ax.plot(behaviour[:, 0], behaviour[:, 1], **BEHAVIOUR)
    ax.plot(greedy[:, 0], greedy[:, 1], **GREEDY)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("auto")
    fig.text(0.02, 0.985, caption, va="top", ha="left", fontsize=8, family="monospace")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def animate(source: str | Path | Mapping[str, Any], out: str | Path, *, seed: int | None = None,
            frames: int = 40, fps: float = 4.0, overrides: Sequence[str] = (),
            on_frame: Callable[[int, int], None] | None = None) -> Animation:
    """Write the animation of one run of ``source`` (a run config, its name, or a results
    folder) to ``out`` (``.gif``; ``.mp4`` when ffmpeg is on the PATH).

    Args:
        seed: the run's seed (default: the config's first).
        frames: about how many episodes to show (a third of them within the change).
        fps: frames per second of the file.
        overrides: ``KEY=VALUE`` overrides of the config, as ``--set``.
        on_frame: told ``(done, total)`` as frames are drawn (the progress bar).

    Raises:
        AnimateError, ConfigError, LayoutError: bad input; nothing is written.
    """
    from dynrl_cli.config import resolve_layout_path
    from dynrl_cli.env import DynamicPathPlanningEnv
    from dynrl_cli.experiment import runner
    from dynrl_cli.world.schedule import KINDS, wall_progress

    out_p = Path(out)
    kind = out_p.suffix.lower()
    if kind not in (".gif", ".mp4"):
        raise AnimateError(f"out {out_p}: must end in .gif or .mp4")
    if kind == ".mp4" and shutil.which("ffmpeg") is None:
        raise AnimateError(f"out {out_p}: writing MP4 needs ffmpeg on the PATH (not found); write a .gif")
    if isinstance(source, Mapping):
        from dynrl_cli.api import load_config

        cfg, base = load_config(source, overrides)
        stored = None
    else:
        cfg, base, stored = _load(source, overrides, seed)
    run_seed = int(seed if seed is not None else cfg.seeds[0])
    eps = frame_episodes(cfg.episodes, cfg.change.start_episode, cfg.change.duration_episodes, frames)
    cfg = cfg.model_copy(update={"seeds": [run_seed],
                                 "record": cfg.record.model_copy(update={"snapshot_episodes": eps})})
    prep = runner.prepare(cfg, base)
    (res,) = list(runner.iter_results(prep.runs()))
    anim = Animation(out_p, [], [], run_seed, cfg.name)
    if stored is not None:
        import pyarrow.parquet as pq

        want = pq.read_table(stored, columns=["episode", "steps"]).sort_by("episode").column("steps")
        same = np.array_equal(np.asarray(want.to_numpy()), res.steps)
        anim.stored_check = (f"the recomputed run equals the stored {stored.name}" if same else
                             f"the recomputed run differs from the stored {stored.name} (another dynrl version?)")
    layout = prep.layout
    env = DynamicPathPlanningEnv(**_env_kwargs(cfg, resolve_layout_path(cfg, base)),
                                 heading_noise_rad=0.0)
    noisy = DynamicPathPlanningEnv(**_env_kwargs(cfg, resolve_layout_path(cfg, base)),
                                   heading_noise_rad=cfg.world.heading_noise_rad)
    images = []
    shot = {int(e): k for k, e in enumerate(res.snapshot_episodes)}
    shown = [e for e in eps if e in shot]
    for i, e in enumerate(shown):
        q = res.snapshot_q[shot[e]]
        greedy = _path(env, q, e, None, cfg.agent.tau, run_seed)
        rng = np.random.default_rng([run_seed, e])
        behaviour = _path(noisy, q, e, rng, cfg.agent.tau, run_seed)
        wall = layout.changing_segment(float(wall_progress(KINDS[cfg.change.kind], e, cfg.change.start_episode,
                                                           cfg.change.duration_episodes,
                                                           cfg.change.hold_episodes)))
        anim.episodes.append(e)
        anim.wall_x.append(float(res.wall_end_x[e]))
        caption = (f"{cfg.name} seed {run_seed}  episode {e:>{len(str(cfg.episodes))}}/{cfg.episodes}\n"
                   f"{cfg.agent.method}: {int(res.steps[e])} steps, {int(res.detections[e])} detections; "
                   f"wall end x {res.wall_end_x[e]:.0f} mm\n"
                   "blue: greedy path   orange: a behaviour episode")
        images.append(_frame(layout, wall, greedy, behaviour, caption, float(cfg.world.agent_radius_mm)))
        if on_frame is not None:
            on_frame(i + 1, len(shown))
    env.close()
    noisy.close()
    if not images:
        raise AnimateError("no episode to show")
    data = _encode(images, kind, fps)
    out_p.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_p.with_name(f".{out_p.name}.tmp")
    tmp.write_bytes(data)
    tmp.replace(out_p)  # atomic: the file is whole or absent
    anim.frames = len(images)
    return anim


def _encode(images: list[np.ndarray], kind: str, fps: float) -> bytes:
    import io

    if kind == ".gif":
        from PIL import Image

        pics = [Image.fromarray(im) for im in images]
        buf = io.BytesIO()
        pics[0].save(buf, format="GIF", save_all=True, append_images=pics[1:],
                     duration=int(round(1000 / fps)), loop=0)
        return buf.getvalue()
    h, w, _ = images[0].shape
    import tempfile

    with tempfile.TemporaryDirectory(prefix="dynrl-animate-") as d:
        target = Path(d) / "out.mp4"
        cmd = ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
               "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
               str(target)]
        proc = subprocess.run(cmd, input=b"".join(im.tobytes() for im in images), capture_output=True)
        if proc.returncode != 0:
            raise AnimateError(f"ffmpeg failed: {proc.stderr.decode(errors='replace').strip()[:200]}")
        return target.read_bytes()
