"""The `ahc` command line: a thin Typer layer over the library.

Overrides are Hydra's (``key=value``, ``group=option``, ``+new=value``); every command
composes ``conf/`` with them, so ``ahc show …`` prints exactly what a command would run with.
"""

from __future__ import annotations

import sys

import typer

from ahc.errors import AhcError

app = typer.Typer(
    name="ahc",
    help="Agile Hauler Curriculum: train, evaluate and compare Unitree Go2 payload-locomotion policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Hydra overrides look like unknown options/arguments to click; pass them through untouched.
OVERRIDES = {"allow_extra_args": True, "ignore_unknown_options": True}


@app.command(context_settings=OVERRIDES)
def show(
    ctx: typer.Context,
    resolve: bool = typer.Option(False, "--resolve", help="Resolve ${...} interpolations."),
) -> None:
    """Print the composed config.

    Examples: `ahc show`, `ahc show curriculum=grid payload=fixed`, `ahc show curriculum.elo.k=16`.
    """
    from omegaconf import OmegaConf

    from ahc.config import compose

    cfg = compose(ctx.args)
    typer.echo(OmegaConf.to_yaml(cfg, resolve=resolve), nl=False)


@app.command("curriculum-demo", context_settings=OVERRIDES)
def curriculum_demo(ctx: typer.Context) -> None:
    """Drive the Elo and grid curricula with a synthetic learner; write Fig 3 / Fig 7 analogues.

    No simulator: a learner whose success probability falls with speed and rises with practice.
    Examples: `ahc curriculum-demo`, `ahc curriculum-demo demo.iterations=3000 curriculum.elo.k=8`,
    `ahc curriculum-demo demo.out=runs/demo-alpha curriculum.elo.alpha=2.5`.
    """
    from ahc.config import compose
    from ahc.curriculum.demo import run_demo

    run_demo(compose(ctx.args))


def main(argv: list[str] | None = None) -> None:
    """Console entry point: user errors become one line on stderr and exit code 2."""
    try:
        app(args=argv, standalone_mode=True)
    except AhcError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
