"""The wall-moving path: CPU time per agent step and calls into the compiled loop.

31 runs x EPISODES episodes of PD on the paper room, in one process: a quiet room
(``change.kind: none``), the wall moving in every episode (``extend`` from episode 0 over
all of them) and the wall at its final length from the start (``abrupt`` at 0), twice
each; then the moving-wall runs with the wall moved from compiled code and, switched
off, from Python, alternately (the records must be the same). Prints one line per timing.

    PYTHONPATH=. .venv/bin/python docs/scripts/wall_path.py [EPISODES]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from dynrl_cli.config import RunConfig
from dynrl_cli.experiment import kernel as K
from dynrl_cli.experiment import runner, warmup
from dynrl_cli.world import physics

ROOT = Path(__file__).resolve().parents[2]
CALLS = [0]
_ROUNDS = K.run_rounds


def _counting(*args: Any) -> Any:
    CALLS[0] += 1
    return _ROUNDS(*args)


def _time(label: str, change: dict[str, Any], episodes: int) -> dict[str, np.ndarray]:
    cfg = RunConfig.model_validate({"episodes": episodes, "seeds": list(range(31)), "change": change,
                                    "world": {"layout": str(ROOT / "dynrl_cli/layouts/paper.yaml")}})
    runs = runner.prepare(cfg, ROOT).runs()
    out: dict[str, np.ndarray] = {}
    CALLS[0] = 0
    c0 = time.process_time()
    runner.execute(runs, lambda r, res: out.__setitem__(r.key, res.steps.copy()))
    cpu = time.process_time() - c0
    steps = sum(int(v.sum()) for v in out.values())
    print(f"{label:34s} {steps:>10,} steps  {cpu / steps * 1e6:6.3f} us/step CPU  "
          f"{CALLS[0]:5d} compiled calls", flush=True)
    return out


def main() -> None:
    episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    warmup.ensure_compiled()
    warmup.warm_up()
    K.run_rounds = _counting  # the engine looks it up on every call
    moving = {"kind": "extend", "start_episode": 0, "duration_episodes": episodes}
    for _ in range(2):
        _time("quiet (kind none)", {"kind": "none"}, episodes)
        _time("the wall moves every episode", moving, episodes)
        _time("the wall final, never moving", {"kind": "abrupt", "start_episode": 0}, episodes)
    native = physics.BatchPhysics.wall_shapes
    from_python = property(lambda self: np.zeros(0, dtype=np.int64))
    ref: dict[str, np.ndarray] | None = None
    for _ in range(3):
        for label, prop in (("moving, moved from compiled code", native),
                            ("moving, moved from Python", from_python)):
            physics.BatchPhysics.wall_shapes = prop  # type: ignore[method-assign]
            out = _time(label, moving, episodes)
            ref = ref or out
            assert all(np.array_equal(out[k], ref[k]) for k in ref), "records differ"
    physics.BatchPhysics.wall_shapes = native  # type: ignore[method-assign]


if __name__ == "__main__":
    main()
