"""Repository contracts: CI runs exactly the README's test command; conf ships with the package."""

import pathlib
import re

import ahc

ROOT = pathlib.Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    setup = text.split("## Set-up", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return [ln.strip() for ln in setup.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def test_readme_has_two_setup_commands_and_ci_runs_the_test_one():
    main, tests = readme_commands()
    assert "ahc train" in main
    assert "pytest" in tests
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in [ln.strip() for ln in ci], ".ci/run must run exactly the README's test command"
    assert any(re.search(r"pip install (-q )?torch==2\.13\.0", ln) for ln in ci)


def test_conf_is_found_through_the_package():
    import importlib.resources

    conf = importlib.resources.files("ahc.conf")
    assert conf.joinpath("config.yaml").is_file()
    for group in ("curriculum", "payload", "gate", "robot", "sim", "env", "algo", "experiment"):
        assert conf.joinpath(group).is_dir(), group
    assert pathlib.Path(ahc.__file__).parent.name == "ahc"
