"""Config composition: the shipped conf composes, and bad overrides are one clear error."""

import pytest

from ahc.config import compose
from ahc.errors import ConfigError


def test_default_config_composes():
    cfg = compose()
    assert cfg.curriculum.name == "elo"
    assert cfg.payload.name == "staged"
    assert cfg.gate.in_success is True


def test_gate_off_keeps_constants_and_switches_both_uses():
    on, off = compose(["gate=on"]), compose(["gate=off"])
    assert off.gate.in_success is False and off.gate.in_reward is False
    assert off.gate.gamma_en == on.gate.gamma_en


@pytest.mark.parametrize("override", ["gate=bogus", "nosuchkey=1", "curriculum=nothing"])
def test_bad_override_is_one_line(override):
    with pytest.raises(ConfigError) as info:
        compose([override])
    assert "\n" not in str(info.value)
    assert "HYDRA_FULL_ERROR" not in str(info.value)


@pytest.mark.parametrize(
    "overrides, message",
    [
        # The field's type (OmegaConf's check as the config is composed), in the project's words.
        (["actuator.lag_steps=abc"], "actuator.lag_steps='abc': expected an integer"),
        (["actuator.motor_offset=[a,b]"], "actuator.motor_offset[0]='a': expected a number"),
        # The choices (the field's Literal) and the ranges (__post_init__), at their full key.
        (
            ["actuator.name=network"],
            "actuator.name='network': must be ideal_pd, the name of the option chosen",
        ),
        (["actuator=dc_motor", "actuator.kp=-1"], "actuator.kp=-1: must be > 0"),
        (["actuator=dc_motor", "actuator.lag_steps=200"], "actuator.lag_steps=200: at most 100 physics"),
        (["eval.trials=0"], "eval.trials=0: must be a positive integer or auto"),
        (["eval.max_speed.payloads_kg=[0,a]"], "eval.max_speed.payloads_kg: 'a' is not a number"),
        (["eval.video.payload_kg=95"], "eval.video.payload_kg: 95 kg is above eval.payload_limit_kg=80 kg"),
        (["logger=wandb", "logger.mode=x"], "logger.mode='x': must be one of online, offline"),
        (["logger=mlflow", "logger.experiment=''"], "logger.experiment='': expected a non-empty name"),
        (["logger.mode=offline"], "logger.mode: no such key in conf/, nothing would read it"),
        (["report.dpi=5000"], "report.dpi=5000: at most 1200"),
        (["report.energy_speeds=[1,-2]"], "report.energy_speeds.1=-2: must be > 0"),
        (["report.capacity.level=1"], "report.capacity.level=1: must be in (0, 1)"),
        (["ablate.seeds=[0,0]"], "ablate.seeds=[0, 0]: expected a non-empty list of distinct integers"),
        (["ablate.seeds=[a]"], "ablate.seeds[0]='a': expected an integer"),
        (
            ["ablate.studies.paper=[ahc,nope]"],
            "ablate.studies.paper: unknown variant 'nope' (conf/variant/: ahc,",
        ),
        (["ablate.studies.paper=[]"], "ablate.studies.paper=[]: expected a non-empty list of variants"),
        (["ablate.studies=3"], "ablate.studies=3: expected a mapping of keys"),
        (["ablate.evaluate=maybe"], "ablate.evaluate='maybe': must be true or false"),
        (["ablate.dir=''"], "ablate.dir='': expected a folder or null"),
        (["robot.payload.nominal_mass=40"], "robot.payload.nominal_mass=40: above max_mass=30 kg"),
        (["robot.model.file=go2.urdf"], "robot.model.file='go2.urdf': expected the name of an MJCF file"),
        (["robot=go2_menagerie", "robot.model.file=go2.xml"], "robot.model.file: no such key in conf/"),
        (["train.keep_checkpoints=-1"], "train.keep_checkpoints=-1: must be a non-negative integer"),
        (["train.cuda_graph=maybe"], "train.cuda_graph='maybe': must be auto, true or false"),
        # A rule of the option itself.
        (["actuator.lag_steps=2"], "actuator=ideal_pd is MuJoCo's servos with no latency or offset"),
        # A key the value of a typed key lacks (Hydra says only that the key cannot be overridden).
        (["sim.contact={x:1}"], "sim.contact: its value has a key that sim.contact lacks"),
        (
            ["payload.stages=[{ranges:[[0,4]],weights:[1],x:1}]"],
            "payload.stages: its value has a key that an item of payload.stages lacks",
        ),
    ],
)
def test_a_typed_group_names_the_key_value_and_rule(overrides, message):
    with pytest.raises(ConfigError) as info:
        compose(["experiment=quick", *overrides])
    assert str(info.value).startswith(message) and "\n" not in str(info.value), str(info.value)


def _leaves(node, prefix=""):
    for k, v in node.items():
        yield from _leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]


@pytest.mark.parametrize("preset", ["paper", "quick", "study"])
def test_experiment_presets_set_only_keys_the_config_has(preset):
    # A preset merges into the config without Hydra's key check, so a key renamed in conf/
    # (env.rewards.compile became env.compile) would linger in a preset and silently do nothing.
    import importlib.resources

    from omegaconf import OmegaConf

    text = importlib.resources.files("ahc.conf").joinpath(f"experiment/{preset}.yaml").read_text()
    raw = OmegaConf.to_container(OmegaConf.create(text))
    groups = [f"{k.removeprefix('override /')}={v}" for d in raw.pop("defaults", []) for k, v in d.items()]
    schema = compose(groups)
    for key in _leaves(raw):
        assert OmegaConf.select(schema, key, default="<absent>") != "<absent>", (preset, key)


def _typed_options():
    """(group, option) of every group declared as dataclasses in Hydra's ConfigStore."""
    import dataclasses

    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    import ahc.conf  # noqa: F401  (registers them)

    for group, entries in sorted(ConfigStore.instance().repo.items()):
        if group == "hydra" or not isinstance(entries, dict):
            continue
        for name, entry in sorted(entries.items()):
            if hasattr(entry, "node") and dataclasses.is_dataclass(OmegaConf.get_type(entry.node)):
                yield group, name.removesuffix(".yaml")


@pytest.mark.parametrize("preset", ["experiment=quick", "experiment=paper", "experiment=study",
                                    "experiment=study_v2", "variant=wtw", "variant=ahc_wo_gate"])  # fmt: skip
def test_every_preset_composes_with_every_option_of_a_typed_group(preset):
    # A typed option refuses a key it lacks: a preset may set only keys that every option of the
    # group has (or choose the option itself), or `ahc eval`/`play` of its runs with another
    # option would fail to compose.
    options = list(_typed_options())
    assert ("actuator", "dc_motor") in options
    for group, option in options:
        compose([preset, f"{group}={option}"], check=False)


def _preset_options():
    """(preset, group, option, its keys) of every conf/experiment/<preset>/<group>/<option>.yaml."""
    import importlib.resources

    from omegaconf import OmegaConf

    root = importlib.resources.files("ahc.conf").joinpath("experiment")
    for preset in sorted(p.name for p in root.iterdir() if p.is_dir()):
        for group in sorted(g.name for g in root.joinpath(preset).iterdir()):
            for f in sorted(root.joinpath(preset, group).iterdir(), key=lambda f: f.name):
                keys = OmegaConf.to_container(OmegaConf.create(f.read_text()))
                yield preset, group, f.name.removesuffix(".yaml"), keys


def test_a_presets_keys_of_one_option_land_on_that_option_only():
    # conf/config.yaml merges them as optional entries, which Hydra skips silently where no file
    # matches: a misspelt preset, group or option would set nothing.
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    from ahc.hydra_app import compose_with_hydra

    found = list(_preset_options())
    assert ("paper", "sim", "warp", {"compile": True}) in found
    for preset, group, option, keys in found:
        assert f"{option}.yaml" in ConfigStore.instance().list(group), (preset, group, option)
        cfg = compose_with_hydra([f"experiment={preset}", f"{group}={option}"])
        assert cfg.hydra.runtime.choices[f"experiment@{group}"] == f"{preset}/{group}/{option}"
        for key in _leaves(keys):
            assert OmegaConf.select(cfg, f"{group}.{key}") == OmegaConf.select(OmegaConf.create(keys), key)
    # Under another option the keys are not merged (sim=mujoco has no compile to carry).
    assert "compile" not in compose(["experiment=paper", "sim=mujoco"]).sim


def test_a_gpu_presets_run_composes_with_another_option(tmp_path):
    # `ahc play` composes a run's own choices with sim=mujoco: the preset's keys of sim=warp, which
    # Hydra recorded as a choice of their own, follow the sim chosen instead of staying pinned.
    import yaml
    from omegaconf import OmegaConf

    from ahc.eval.config import run_config
    from ahc.hydra_app import compose_with_hydra
    from ahc.rundir import RunDir

    composed = compose_with_hydra(["experiment=paper"])
    (tmp_path / ".hydra").mkdir()
    hydra = {"hydra": {"runtime": {"choices": OmegaConf.to_container(composed.hydra.runtime.choices)}}}
    assert hydra["hydra"]["runtime"]["choices"]["experiment@sim"] == "paper/sim/warp"
    (tmp_path / ".hydra" / "hydra.yaml").write_text(yaml.safe_dump(hydra))
    saved = OmegaConf.to_container(compose(["experiment=paper"]))
    (tmp_path / ".hydra" / "config.yaml").write_text(yaml.safe_dump(saved))
    assert run_config(RunDir(tmp_path)).sim.compile is True
    cpu = run_config(RunDir(tmp_path), ["sim=mujoco", "device=cpu"])
    assert cpu.sim.name == "mujoco" and "compile" not in cpu.sim and cpu.env.num_envs == 8192


def test_paper_preset_turns_the_throughput_levers_on_and_study_keeps_them_off():
    from omegaconf import OmegaConf

    paper, study = compose(["experiment=paper"]), compose(["experiment=study"])
    levers = ("env.compile", "sim.compile", "algo.compile", "algo.amp")
    assert all(OmegaConf.select(paper, k) is True for k in levers) and paper.algo.networks.align_inputs == 8
    assert all(OmegaConf.select(study, k) is False for k in levers)
    assert study.algo.networks.align_inputs == 0


def test_a_run_keeps_composing_when_a_typed_group_lost_one_of_its_keys(tmp_path):
    # A run trained when `gate` had a key that conf/ has since removed: a typed group refuses it,
    # nothing reads it, so `ahc eval` / `play` / `export` of the run drop it; an untyped key stays.
    import yaml
    from omegaconf import OmegaConf

    from ahc.eval.config import run_config
    from ahc.rundir import RunDir

    saved = OmegaConf.to_container(compose(["experiment=quick", "gate=off"]))
    saved["gate"]["retired_key"] = 1
    saved["success"]["retired_key"] = 2
    saved["retired_key"] = 3
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text(yaml.safe_dump(saved))
    cfg = run_config(RunDir(tmp_path), ["eval.trials=3"])
    assert "retired_key" not in cfg.gate and cfg.gate.in_success is False and "retired_key" not in cfg.success
    assert cfg.retired_key == 3
    assert cfg.env.num_envs == saved["env"]["num_envs"] and cfg.eval.trials == 3
