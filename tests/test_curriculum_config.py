"""Validation of commands/success/curriculum/payload/gate values: one clear line, exit 2 in the CLI."""

import pytest

from ahc.cli import main
from ahc.config import compose
from ahc.errors import ConfigError

BAD = [
    ("payload.stages.0.weights=[0.5]", "payload.stages.0.weights=[0.5]: shares must sum to 1"),
    ("payload.stages.1.weights=[0.5,0.6]", "payload.stages.1.weights"),
    ("payload.stages.1.weights=[1.0]", "one share per range"),
    ("payload.stages.0.ranges=[[-1.0,4.0]]", "payload.stages.0.ranges.0=[-1, 4]: must lie inside"),
    ("payload=fixed payload.range=[-2.0,3.0]", "payload.range"),
    ("payload.advance.window=0", "payload.advance.window=0: must be a positive integer"),
    ("payload.advance.win_rate=1.5", "payload.advance.win_rate=1.5: must be in [0, 1]"),
    ("payload.name=heavy", "payload.name='heavy': must be staged, the name of the option chosen"),
    ("payload.stages=[{ranges:[[0,4]]}]", "payload.stages.0.weights: missing from the config"),
    ("payload=fixed payload.advance.window=3", "payload.advance.window: no such key in conf/"),
    ("commands.resolution=[0.0,0.5]", "commands.resolution=[0.0, 0.5]: both entries must be > 0"),
    ("commands.resolution=[-0.5,0.5]", "commands.resolution"),
    ("commands.vx_limits=[-2.0,4.1]", "commands.vx_limits=[-2, 4.1]: must span a whole number"),
    ("commands.vx_limits=[4.0,-2.0]", "low must be <= high"),
    ("commands.initial_vx=[-1.0,9.0]", "commands.initial_vx"),
    ("commands.initial_vx=[0.1,0.2]", "must contain the centre of at least one grid cell"),
    ("curriculum.alpha=0", "curriculum.alpha=0: must be > 0"),
    ("curriculum.beta=-1.0", "curriculum.beta=-1: must be > 0"),
    ("curriculum.tau=0", "curriculum.tau=0: must be > 0"),
    ("curriculum.k=-3", "curriculum.k"),
    ("curriculum.k=fast", "curriculum.k"),
    ("curriculum.loop_gain=0", "curriculum.loop_gain=0: must be > 0"),
    ("curriculum.update_every=0", "curriculum.update_every=0: must be `segment` or an integer >= 1"),
    ("curriculum.update_every=window", "curriculum.update_every=window"),
    ("curriculum.delta=0", "curriculum.delta"),
    ("curriculum.policy_score=median", "curriculum.policy_score='median': must be one of mean_win, paper"),
    ("curriculum.participants=all", "curriculum.participants"),
    ("curriculum.new_task_rating=zero", "curriculum.new_task_rating"),
    ("curriculum.initial_rating=abc", "curriculum.initial_rating"),
    ("curriculum=grid curriculum.increment=1.5", "curriculum.increment=1.5: must be in (0, 1]"),
    ("curriculum=grid curriculum.k=3", "curriculum.k: no such key in conf/"),
    ("success.gamma_v=0", "success.gamma_v=0: must be in (0, 1]"),
    ("success.gamma_w=1.2", "success.gamma_w=1.2"),
    ("success.sigma_x=0", "success.sigma_x=0: must be > 0"),
    ("success.rule=median", "success.rule='median': must be one of ahc, wtw"),
    ("success.wtw.tracking_lin_vel=1.5", "success.wtw.tracking_lin_vel=1.5: must be in [0, 1]"),
    ("success.gamma_v=abc", "success.gamma_v='abc': expected a number"),
    ("+success.gamma=0.5", "success.gamma: no such key in conf/, nothing would read it"),
    ("commands.vy_range=[0.5]", "commands.vy_range=[0.5]: expected a [low, high] pair"),
    ("commands.resolution=[0.5]", "commands.resolution=[0.5]: expected a list of 2 numbers"),
    ("commands.wz_limits=[a,1]", "commands.wz_limits[0]='a': expected a number"),
    ("gate.gamma_en=0", "gate.gamma_en=0: must be in (0, 1]"),
    ("gate.epsilon=0", "gate.epsilon=0: must be > 0"),
    ("gate.gravity=-9.81", "gate.gravity"),
    ("gate.in_success=maybe", "gate.in_success='maybe': must be true or false"),
    ("gate.lambda_x=-1", "gate.lambda_x"),
    ("gate.gamma_en=[0.5,0.6]", "gate.gamma_en=[0.5, 0.6]: expected a list of 7 numbers"),
    ("gate.gamma_en=[0.5,0.6,0.7,0.7,0.7,0.7,1.2]", "every value must be in (0, 1]"),
    ("gate.bands=[0.5,1.0]", "gate.bands=[0.5, 1.0]: lower edges (m/s) from 0, increasing"),
    ("gate.bands=[0.0,1.0,1.0] gate.gamma_en=0.5", "gate.bands"),
    ("gate.statistic=median", "gate.statistic='median': must be one of segment, step_mean"),
    ("gate.threshold=adaptive", "gate.threshold"),
    ("gate.reject_share=1", "gate.reject_share=1: must be in (0, 1)"),
    ("gate.follow.segments=0", "gate.follow.segments=0: must be a positive integer"),
]


@pytest.mark.parametrize(("override", "message"), BAD)
def test_bad_values_are_one_line_config_errors(override, message):
    with pytest.raises(ConfigError) as info:
        compose(override.split())
    text = str(info.value)
    assert message in text
    assert "\n" not in text


def test_demo_values_are_validated():
    with pytest.raises(ConfigError, match="demo.learner.temperature=0: must be > 0"):
        compose(["+demo=synthetic", "demo.learner.temperature=0"])
    with pytest.raises(ConfigError, match="demo.baseline.increment"):
        compose(["+demo=synthetic", "demo.baseline.increment=0"])
    with pytest.raises(ConfigError, match="demo.gate_share=1: must be in"):
        compose(["+demo=synthetic", "demo.gate_share=1"])
    with pytest.raises(ConfigError, match="demo.learner.ceiling_vx=-1: must be > 0"):
        compose(["+demo=synthetic", "demo.learner.ceiling_vx=-1"])
    with pytest.raises(ConfigError, match="demo.rows=1.5: expected an integer"):
        compose(["+demo=synthetic", "demo.rows=1.5"])
    with pytest.raises(ConfigError, match="demo.baseline=3: expected a mapping"):
        compose(["+demo=synthetic", "demo.baseline=3"])
    # The baseline is any curriculum option, typed and checked as that option.
    cfg = compose(["+demo=synthetic", "curriculum@demo.baseline=elo", "demo.baseline.k=8"])
    assert cfg.demo.baseline.name == "elo" and cfg.demo.baseline.k == 8


def test_defaults_and_variants_validate():
    for overrides in (
        [],
        ["curriculum=grid"],
        ["curriculum=uniform"],
        ["payload=fixed"],
        ["payload=none"],
        ["gate=off"],
        ["gate=reward_only"],
        ["variant=ahc_reward_only"],
        ["gate.threshold=fixed"],
        ["experiment=study"],
        ["curriculum.update_every=segment"],
    ):
        compose(overrides)
    compose(["+demo=synthetic"])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["show", "payload.stages.0.weights=[0.5]"], "payload.stages.0.weights=[0.5]: shares must sum to 1"),
        (["show", "curriculum.beta=0"], "curriculum.beta=0: must be > 0"),
        (["curriculum-demo", "curriculum.alpha=-1"], "curriculum.alpha=-1: must be > 0"),
        (["show", "success.rule=median"], "success.rule='median': must be one of ahc, wtw"),
        (["show", "commands.initial_vx=[0.1,0.2]"], "must contain the centre of at least one grid cell"),
        (["curriculum-demo", "demo.learner.spill=2"], "demo.learner.spill=2: must be in [0, 1]"),
    ],
)
def test_cli_exits_2_with_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [err.strip()]
    assert message in err and "Traceback" not in err


def test_the_paper_variants_differ_where_the_paper_says():
    """AHC and AHC (w/o) share the staged payload curriculum; WTW draws from the same span of
    payloads (§V-A: "the same payload randomization range") from its first iteration."""
    ahc, wo, wtw = (compose([f"variant={v}"]) for v in ("ahc", "ahc_wo_gate", "wtw"))
    assert ahc.payload == wo.payload and ahc.payload.name == "staged"
    ranges = [r for stage in ahc.payload.stages for r in stage.ranges]
    assert wtw.payload.name == "fixed"
    assert list(wtw.payload.range) == [min(lo for lo, _ in ranges), max(hi for _, hi in ranges)]
    assert (ahc.curriculum.name, wo.curriculum.name, wtw.curriculum.name) == ("elo", "elo", "grid")
    assert ahc.gate.in_success and not wo.gate.in_success and not wtw.gate.in_success
    assert wtw.success.rule == "wtw"
