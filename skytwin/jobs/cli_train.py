"""``skytwin train``: train a learned method, one run or one run per seed.

A command of the ``skytwin`` command line (:mod:`skytwin.jobs.cli` registers it on its
app), apart from ``cli.py`` so that each command group is one module.
"""

from __future__ import annotations

from pathlib import Path

import typer

from skytwin.jobs.options import CONFIG, SETS, SUITE, _method_or_fail, config_from, fail, help_text

_LEARNED_HELP = "learned method (skytwin.methods): " + help_text(("learned",))


def train(
    method: str = typer.Option("dt-td3", help=_LEARNED_HELP),
    preset: str = typer.Option(
        None,
        help="network preset: compact, compact-loc, compact-v1, mlp, paper (default: the method's)",
    ),
    steps: int = typer.Option(100_000, min=1, help="environment steps in total"),
    seed: int = typer.Option(0, help="training seed (agent, env rng, scenes)"),
    out: str = typer.Option(None, help="run folder (default runs/<method>)"),
    resume: bool = typer.Option(False, help="continue the run in --out from its checkpoint"),
    allow_changes: bool = typer.Option(
        False, help="with --resume: accept another --seed or config (recorded)"
    ),
    train_freq: int = typer.Option(1, min=1, help="env steps per gradient update"),
    envs: int = typer.Option(
        1, help="missions stepped together (batched env; > 1: batch 1024, utd 0.25)"
    ),
    utd: float = typer.Option(
        None,
        help="gradient updates per env step, summed over --envs (default 1 / --train-freq;"
        " 0.25 with --envs > 1)",
    ),
    buffer_size: int = typer.Option(None, min=1, help="replay capacity (default 300 000)"),
    learning_starts: int = typer.Option(None, min=0, help="random steps first (default 5000)"),
    batch_size: int = typer.Option(None, help="mini-batch (default 256; 1024 with --envs > 1)"),
    max_minutes: float = typer.Option(None, help="stop cleanly after this wall time (> 0)"),
    eval_every: int = typer.Option(20, min=1, help="episodes between evaluations"),
    eval_every_minutes: float = typer.Option(
        None, help="minutes of wall time between evaluations, instead of --eval-every"
    ),
    checkpoint_every: int = typer.Option(10, min=1, help="episodes between checkpoints"),
    threads: int = typer.Option(1, min=1, help="torch threads"),
    compile_networks: bool = typer.Option(
        False, "--compile", help="torch.compile the networks (rounded differently; may not pay)"
    ),
    seeds: str = typer.Option(
        None, help="one run per seed A:B into OUT/seed-<s>, side by side (instead of --seed)"
    ),
    backend: str = typer.Option("local", help="with --seeds: local (process pool) or ray"),
    workers: int = typer.Option(None, min=1, help="with --seeds: runs at once (default: cores)"),
    address: str = typer.Option(None, help="with --seeds: Ray cluster address"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Train a learned method on freshly generated cities; writes policy.pt and policy.json."""
    from skytwin.config import ConfigError
    from skytwin.learning.learner import TrainingError
    from skytwin.learning.method_run import TrainingInterruptedError, outcome, train_method
    from skytwin.learning.spec import RunSpec
    from skytwin.radio.raytrace import RayTracerMissingError

    m = _method_or_fail(method)
    if not m.learned:
        fail(f"method {method!r} is a {m.kind} method; it needs no training")
    out = _run_folder(out, m.name)
    try:
        spec = RunSpec(
            steps=steps,
            seed=seed,
            preset=preset or m.preset,
            train_freq=train_freq,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            max_minutes=max_minutes,
            eval_every=eval_every,
            checkpoint_every=checkpoint_every,
            threads=threads,
            compile_networks=compile_networks,
            envs=envs,
            utd=utd,
            eval_every_minutes=eval_every_minutes,
        )
    except ValueError as err:  # a --max-minutes, --envs or --utd that cannot run
        fail(str(err))
    cfg = config_from(config, sets, suite)
    if seeds is not None:
        where = (backend, workers, address)
        _train_seeds(m, spec, seeds, out, cfg, resume, where)
        return
    try:
        record = train_method(m, spec, out, resume=resume, cfg=cfg, allow_changes=allow_changes)
    except TrainingInterruptedError as err:
        typer.secho(str(err), fg=typer.colors.YELLOW, err=True)
        raise typer.Exit(code=130) from None
    except (TrainingError, ConfigError, ValueError, OSError, RayTracerMissingError) as err:
        fail(str(err))
    typer.echo(outcome(record, out))


def _run_folder(out: str | None, method: str) -> str:
    """``train --out``: the run folder (default runs/<method>); an empty one is exit 2."""
    from skytwin.outputs import OutputPathError, named

    if out is None:
        return f"runs/{method}"
    try:
        named(out)
    except OutputPathError as err:
        fail(str(err))
    return out


def _train_seeds(m, spec, seeds: str, out: str, cfg, resume: bool, where: tuple) -> None:
    """``train --seeds``: one run per seed side by side, then the summary (or exit 2)."""
    import json

    from skytwin.config import ConfigError
    from skytwin.evaluate import parse_seeds
    from skytwin.learning.learner import TrainingError
    from skytwin.learning.resume import check_steps
    from skytwin.learning.seed_runs import train_seeds

    try:
        chosen = parse_seeds(seeds, "--seeds")
        if not resume:
            check_steps(m, spec, cfg, None, Path(out))
        summary = train_seeds(m, spec, chosen, out, cfg, resume, *where)
    except (TrainingError, ConfigError, ValueError, OSError, RuntimeError) as err:
        fail(str(err))
    typer.echo(json.dumps(summary))
