"""The `ahc` command line: a thin Typer layer over the library.

Overrides are Hydra's (``key=value``, ``group=option``, ``+new=value``); every command
composes ``conf/`` with them, so ``ahc show …`` prints exactly what a command would run with.
"""

from __future__ import annotations

import contextlib
import sys

import typer

from ahc.errors import AhcError, os_error
from ahc.stop_signals import Interrupted

app = typer.Typer(
    name="ahc",
    help="Agile Hauler Curriculum: train, evaluate and compare Unitree Go2 payload-locomotion policies.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
)

# Each command imports what it runs inside its body, so that `ahc --help`, `ahc CMD --help` and
# shell completion load Typer alone (no Hydra, no torch).

# Hydra overrides look like unknown options/arguments to click; pass them through untouched.
OVERRIDES = {"allow_extra_args": True, "ignore_unknown_options": True}


@contextlib.contextmanager
def _exit_code_of_stop_signals():
    """A training stopped by a signal (its checkpoint written) exits with 128 + the signal, as a
    shell reports a process the signal ended (Typer would turn every interrupt into 130)."""
    try:
        yield
    except Interrupted as exc:
        sys.exit(128 + exc.signum)


@app.command(context_settings=OVERRIDES)
def train(ctx: typer.Context) -> None:
    """Train a Go2 policy; one run folder per job under runs/.

    Overrides are Hydra's; so are its flags. Examples:

      ahc train                                   # AHC: experiment=quick on CPU, =paper with CUDA + Warp

      ahc train variant=wtw seed=3                # the Walk-These-Ways baseline

      ahc train variant=ahc_wo_gate               # AHC w/o the energy gate

      ahc train -m seed=0,1,2 variant=ahc,wtw     # a sweep (one folder per job)

      ahc train -m hydra/launcher=joblib seed=0,1 # jobs in parallel (the sweep extra)

      ahc train resume=runs/2026-12-13_10-00-00_elo_s0   # continue a killed run

      ahc train distributed=true                  # one rank per GPU of the node

      ahc train -m hydra/launcher=joblib_gpu seed=0,1  # a job per GPU

      ahc train --cfg job curriculum=grid         # print the job's config and exit
    """
    from ahc.hydra_app import launch_train

    with _exit_code_of_stop_signals():
        launch_train(ctx.args)


@app.command(context_settings=OVERRIDES)
def show(
    ctx: typer.Context,
    resolve: bool = typer.Option(False, "--resolve", help="Resolve ${...} interpolations."),
) -> None:
    """Print the composed config.

    Examples: `ahc show`, `ahc show curriculum=grid payload=fixed`, `ahc show curriculum.k=16`.
    """
    from omegaconf import OmegaConf

    from ahc.config import compose
    from ahc.hydra_app import default_experiment

    cfg = compose(default_experiment(ctx.args))
    typer.echo(OmegaConf.to_yaml(cfg, resolve=resolve), nl=False)


@app.command(context_settings=OVERRIDES)
def report(
    ctx: typer.Context,
    runs_dir: str = typer.Argument(..., help="A folder of runs (searched recursively)."),
) -> None:
    """Aggregate every run under RUNS_DIR into RUNS_DIR/report/: CSV tables,
    PNG figures and report.md.

    Runs are seeds of one variant only where everything that defines the
    experiment agrees (every config key but report.ignore's: seed, run folder,
    device, bookkeeping); runs that differ are rows of their own, named by what
    differs (the paper's AHC, AHC w/o and WTW by name). An unfinished run is its
    own variant, "… (unfinished)"; corrupt parts and metrics.csv files with
    repeated or torn rows are listed as skipped, with the reason. Settings: report.* (ahc/report/settings.py). Examples:

      ahc report runs/ablate_2026-12-13_10-00-00

      ahc report runs report.failure_fraction=0.9 report.out=report_strict
    """
    from ahc.config import compose
    from ahc.report.build import build_report, print_summary
    from ahc.report.settings import ReportSettings

    cfg = compose(ctx.args)
    print_summary(build_report(runs_dir, ReportSettings.from_config(cfg), defaults=compose([], check=False)))


@app.command(context_settings=OVERRIDES)
def ablate(ctx: typer.Context) -> None:
    """Train and evaluate the default AHC config and the variants the
    overrides name, over ablate.seeds, as one Hydra multirun; then report.

    A setting (ablate.settings: experiment, env.num_envs, train.*, eval.*, …)
    or a Hydra override applies to every job. Any other override is a variant
    axis with its default value added; the jobs are the cross product of the
    axes × the seeds. A failed job leaves FAILED in its folder, the others go
    on, and the exit code is then 1. Examples:

      ahc ablate gate=off                         # AHC vs AHC w/o

      ahc ablate paper                            # AHC, AHC w/o, WTW

      ahc ablate curriculum=grid,elo gate=on,off  # 4 variants

      ahc ablate paper ablate.seeds=\\[0,1,2,3,4] hydra/launcher=joblib

      ahc ablate paper experiment=paper hydra/launcher=submitit_slurm
    """
    from ahc.ablate import launch_ablate

    with _exit_code_of_stop_signals():
        launch_ablate(ctx.args)


@app.command("curriculum-demo", context_settings=OVERRIDES)
def curriculum_demo(ctx: typer.Context) -> None:
    """Drive the Elo and grid curricula with a synthetic learner; write Fig 3 / Fig 7 analogues.

    No simulator: a learner whose success probability falls with speed and rises with practice
    (`conf/demo/synthetic.yaml`). `curriculum.*` tunes the curriculum under test (elo by
    default), `demo.baseline.*` the one it is compared with (grid), `demo.learner.*` the learner.
    Examples: `ahc curriculum-demo`, `ahc curriculum-demo demo.iterations=1000 curriculum.k=8`,
    `ahc curriculum-demo demo.out=runs/demo-alpha curriculum.alpha=2.5 curriculum.tau=0.1`.
    """
    from ahc import preflight
    from ahc.config import compose
    from ahc.curriculum.demo import run_demo

    # The demo group is not in the training defaults; select it unless the user picked one.
    args = list(ctx.args)
    if not any(a.lstrip("+~").startswith("demo=") for a in args):
        args.insert(0, "+demo=synthetic")
    cfg = compose(args)
    preflight.writable(str(cfg.demo.out), f"demo.out={cfg.demo.out}")
    run_demo(cfg)


@app.command("eval", context_settings=OVERRIDES)
def eval_(ctx: typer.Context, run: str = typer.Argument(..., help="A run folder of ahc train.")) -> None:
    """Evaluate a run's checkpoint (paper Figs 5–6, Table II): max speed, tracking, power/CoT, max payload.

    Writes RUN/eval/{max_speed,tracking,energy,max_payload}.csv and eval.json; settings are the
    eval group's (`eval.*`, ahc/eval/config.py), on top of the run's own config. Examples:

      ahc eval runs/<run>                                   # every protocol, latest checkpoint

      ahc eval runs/<run> checkpoint=300 eval.trials=20     # iteration 300, 20 trials each

      ahc eval runs/<run> eval.protocols=\\[tracking,energy] device=cuda sim=warp

      ahc eval runs/<run> video=true eval.protocols=[] eval.video.vx=3 eval.video.payload_kg=15
    """
    from ahc.eval.runner import evaluate

    evaluate(run, ctx.args)


@app.command(context_settings=OVERRIDES)
def play(ctx: typer.Context, run: str = typer.Argument(..., help="A run folder of ahc train.")) -> None:
    """Watch and steer a run's policy live in the browser; prints the URL to open, Ctrl-C stops.

    The envs (play.num_envs, default 1) run in real time on CPU MuJoCo (sim=mujoco, also for a
    GPU run's checkpoint) with the deterministic policy; sliders set v_x, v_y, ω_z, the payload
    (live) and the behaviour command; buttons pause, step, reset and push; the readouts show
    commanded vs measured speed, power (Eq 13), the gait phase and falls. Needs the `play` extra
    (pip install -e ".\\[play]": viser). Settings: play.* (ahc/play/config.py). Examples:

      ahc play runs/<run>                                   # http://127.0.0.1:8080

      ahc play runs/<run> checkpoint=300 play.port=8081 play.num_envs=4

      ahc play runs/<run> play.host=0.0.0.0 play.payload_kg=10 play.speed=0.5
    """
    from ahc.play.server import play as serve

    serve(run, ctx.args)


@app.command(context_settings=OVERRIDES)
def export(ctx: typer.Context, run: str = typer.Argument(..., help="A run folder of ahc train.")) -> None:
    """Export a run's policy for deployment into RUN/export/: policy.pt, policy.onnx, deploy.json.

    The exported module maps the raw observation history (oldest first, H·D numbers) to the
    action mean, normalisation included. ONNX needs the `onnx` package (pip install -e
    ".\\[export]"); without it only TorchScript is written. Examples: `ahc export runs/<run>`,
    `ahc export runs/<run> checkpoint=300`.
    """
    from ahc.eval.export import export_run

    export_run(run, ctx.args)


@app.command(context_settings=OVERRIDES)
def portable(ctx: typer.Context, run: str = typer.Argument(..., help="A run folder of ahc train.")) -> None:
    """Write RUN/checkpoints/portable.pt: the checkpoint less its per-env state, to carry the run
    to another machine.

    It keeps what the run needs to go on (networks, normalisers, optimiser, curricula, the gate's
    thresholds and segment log, every random generator, the counters) and leaves out the envs'
    state (simulator, observation history, episode sums), which grows with env.num_envs.
    `ahc train resume=RUN` in a folder whose newest checkpoint it is starts every env afresh and
    goes on, not bit for bit. Examples: `ahc portable runs/<run>`, `ahc portable runs/<run>
    checkpoint=300`.
    """
    from ahc.portable import describe, write_portable

    typer.echo(describe(write_portable(run, ctx.args)))


def main(argv: list[str] | None = None) -> None:
    """Console entry point: user errors become one line on stderr and exit code 2."""
    try:
        app(args=argv, standalone_mode=True)
    except AhcError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:
        # The machine refused a file operation (a full disk, a read-only folder, a name too
        # long): about the machine, not a bug, so one line too.
        typer.echo(f"error: {os_error(exc)}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
