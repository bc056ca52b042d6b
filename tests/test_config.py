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
