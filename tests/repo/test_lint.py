"""The lint session's checks (ruff's lint and format, mypy's types) run in CI as tests."""

import importlib.util
import pathlib
import subprocess
import sys

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[2]
PATHS = ["ahc", "tests", "benchmarks", "noxfile.py"]
# What each check runs; .pre-commit-config.yaml's hooks (and so `nox -s lint`) run the same.
COMMANDS = {
    "ruff check": ["ruff", "check", *PATHS],
    "ruff format": ["ruff", "format", "--check", *PATHS],
    # The files and settings are pyproject.toml's [tool.mypy]; its cache (.mypy_cache) speeds reruns.
    "mypy": ["mypy"],
}


def check(name: str) -> None:
    tool, *args = COMMANDS[name]
    if importlib.util.find_spec(tool) is None:
        pytest.skip(f"{tool} is not installed (pip install -e '.[test]')")
    command = [sys.executable, "-m", tool, *args]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, f"`{' '.join(command)}` failed:\n{done.stdout}{done.stderr}"


def test_ruff_check_is_clean():
    check("ruff check")


def test_ruff_format_is_clean():
    check("ruff format")


def test_mypy_is_clean():
    check("mypy")


def test_pre_commit_and_the_lint_session_run_these_commands():
    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    hooks = [hook for repo in config["repos"] for hook in repo["hooks"]]
    assert all(repo["repo"] == "local" for repo in config["repos"]), "local hooks work offline"
    # language: system runs the installed (pinned) tools; pass_filenames: false checks the whole tree.
    assert all(h["language"] == "system" and h.get("pass_filenames") is False for h in hooks), hooks
    ran = sorted([*h["entry"].split(), *h.get("args", [])] for h in hooks)
    assert ran == sorted(COMMANDS.values())
    assert '"pre-commit", "run", "--all-files"' in (ROOT / "noxfile.py").read_text()
