"""``dynrl bench``: the engine's speed against the straightforward loop (and variants)."""

from __future__ import annotations

from typing import Annotated, Any

import typer


def bench(
    runs: Annotated[int, typer.Option("--runs", min=1, max=2000, help="Runs in the workload.")] = 31,
    episodes: Annotated[int, typer.Option("--episodes", min=2, help="Episodes per run.")] = 20,
    reference_runs: Annotated[int | None, typer.Option(
        "--reference-runs", min=2, help="Run the slow reference on only the first N runs.")] = None,
    scaling: Annotated[bool, typer.Option(
        "--scaling", help="Also time the engine on 31, 62, 124 and 248 runs.")] = False,
    repeat: Annotated[int, typer.Option(
        "--repeat", min=1, max=20,
        help="Measure N side-by-side pairs (engine, then reference) and report the "
             "median ratio; on a shared machine one pair can be off by a third.")] = 1,
    json_out: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
    vector: Annotated[bool, typer.Option(
        "--vector", help="Instead: the native Gymnasium vector env against SyncVectorEnv, "
                         "--runs envs, random actions.")] = False,
    whole_process: Annotated[bool, typer.Option(
        "--whole-process", help="Instead: `dynrl run` of 31 seeds x 150 episodes (change at 50 "
                                "over 20) as a whole process, against the reference loop.")] = False,
    cold_start: Annotated[bool, typer.Option(
        "--cold-start", help="Instead: cold compile, first and warm `dynrl run`, --version, "
                             "--help, each timed as a process.")] = False,
) -> None:
    """Agent steps per second of the batch engine and of the straightforward loop.

    Both run the same workload (PD on the paper room, the change in the middle, the same
    seeds and episodes) one after the other in this process, on one core; the ratio is
    the engine's speed-up. They also report mean steps per episode, which must agree.

    With --vector: the same for the Gymnasium vector env (2000 steps of --runs envs).

    Example:

        dynrl bench --runs 31 --episodes 20 --repeat 3
    """
    import json
    import time

    if vector:
        from dynrl_cli.bench_vector import print_vector_bench

        print_vector_bench(runs, repeat, json_out)
        return

    if whole_process or cold_start:
        from dynrl_cli.bench_process import measure_process

        _print_process(measure_process(whole_process, cold_start, reference_runs), json_out)
        return
    from dynrl_cli.bench import BenchResult, median_pair, paper_world
    from dynrl_cli.bench import scaling as run_scaling

    if not json_out:
        typer.echo(_estimate(runs, episodes, reference_runs or runs, repeat, scaling), err=True)
    t_start = time.perf_counter()

    def said(i: int, p: BenchResult) -> None:
        if repeat > 1 and not json_out:
            per = (time.perf_counter() - t_start) / (i + 1)
            left = f", about {_minutes(per * (repeat - i - 1))} left" if i + 1 < repeat else ""
            typer.echo(f"pair {i + 1}/{repeat}: engine {p.engine_rate:,.0f} steps/s, reference "
                       f"{p.reference_rate:,.0f} steps/s, ratio {p.ratio:.1f}{left}", err=True)

    world = paper_world()
    res, ratios = median_pair(world, runs, episodes, reference_runs, repeat, on_pair=said)
    rows = run_scaling(world, [31, 62, 124, 248], episodes) if scaling else []
    if json_out:
        typer.echo(json.dumps({**res.as_dict(), "ratios": ratios, "scaling": rows}, indent=2))
        return
    ref_n = min(reference_runs or runs, runs)  # the reference runs the first of the runs
    more = (f"; --reference-runs {reference_runs} is more than the {runs} runs"
            if reference_runs is not None and reference_runs > runs else "")
    typer.echo(f"workload: {runs} runs x {episodes} episodes, PD, paper room "
               f"(reference on {ref_n} runs{more})")
    typer.echo(f"engine     {res.engine_rate:>12,.0f} agent steps/s  "
               f"({res.engine_steps:,} steps in {res.engine_s:.2f} s)")
    typer.echo(f"reference  {res.reference_rate:>12,.0f} agent steps/s  "
               f"({res.reference_steps:,} steps in {res.reference_s:.2f} s)")
    typer.echo(f"ratio      {res.ratio:>12.1f} x" + (
        f"  (median of {repeat} pairs: {', '.join(f'{r:.1f}' for r in ratios)})"
        if repeat > 1 else ""))
    typer.echo(f"mean steps/episode: engine {res.engine_mean_steps:.1f}, reference "
               f"{res.reference_mean_steps:.1f} (difference {res.mean_diff_se:.2f} standard "
               f"errors; {res.identical_runs} of {ref_n} runs identical episode by episode)")
    typer.echo(f"peak memory {res.peak_rss_mb:.0f} MB (whole process); warm-up {res.warmup_s:.1f} s")
    for r in rows:
        typer.echo(f"scaling: {r['runs']:>4} runs  {r['steps']:>11,} steps  {r['seconds']:7.2f} s  "
                   f"{r['us_per_step']:.3f} us/step  {r['s_per_run']:.3f} s/run")


#: What the estimate before a bench assumes (measured with `dynrl bench` on the 2-core
#: machine of docs/performance.md): the reference loop's agent steps per second, low and
#: high, and the engine's; and the mean steps per episode of the first 20 episodes of the
#: paper room (about 1,500, falling to about 700 over the first 200).
_REF_RATES = (20_000.0, 96_000.0)
_ENGINE_RATE = 300_000.0


def _steps_per_episode(episodes: int) -> float:
    return 1500.0 * min(1.0, (episodes / 20.0) ** -0.33)


def _minutes(s: float) -> str:
    return f"{s:.0f} s" if s < 90 else f"{s / 60:.1f} min"


def _estimate(runs: int, episodes: int, ref_runs: int, repeat: int, scaling: bool) -> str:
    """The line bench prints before it starts: how much work, and about how long it takes."""
    spe = _steps_per_episode(episodes)
    ref_steps = ref_runs * episodes * spe
    eng_s = runs * episodes * spe / _ENGINE_RATE
    lo, hi = (repeat * (ref_steps / r + eng_s) for r in reversed(_REF_RATES))
    if scaling:
        extra = sum(n * episodes * spe for n in (31, 62, 124, 248)) / _ENGINE_RATE
        lo, hi = lo + extra, hi + extra
    return (f"bench: {repeat} pair(s) of the engine on {runs} runs and the reference loop on {ref_runs} runs, "
            f"{episodes} episodes each (about {ref_steps:,.0f} reference steps a pair): about "
            f"{_minutes(lo)} to {_minutes(hi)} on a machine like the one in docs/performance.md, "
            "more on a busy one")


def _print_process(out: dict[str, Any], json_out: bool) -> None:
    """What ``--whole-process`` and ``--cold-start`` print."""
    import json

    if json_out:
        typer.echo(json.dumps(out, indent=2))
        return
    for name, t in out.get("cold_start", {}).items():
        typer.echo(f"{name:<28} {t['wall_s']:7.2f} s wall  {t['cpu_s']:7.2f} s CPU")
    w = out.get("whole_process")
    if w:
        typer.echo(f"whole process: dynrl run, {w['seeds']} seeds x {w['episodes']} episodes, change "
                   f"at {w['change_start']} over {w['change_duration']}: {w['engine_steps']:,} "
                   f"steps in {w['run_wall_s']:.2f} s wall ({w['run_cpu_s']:.2f} s CPU)")
        typer.echo(f"reference loop: {w['reference_steps']:,} steps of {w['reference_runs']} runs "
                   f"in {w['reference_s']:.2f} s, so {w['reference_s_for_engine_steps']:.1f} s "
                   f"for the engine's steps")
        typer.echo(f"ratio {w['ratio']:.1f} x (reference loop time / whole dynrl run wall time)")
