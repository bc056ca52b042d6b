"""The lint session's checks (ruff's lint and format, mypy's types) run in CI as tests."""

import importlib.util
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PATHS = ["ahc", "tests", "benchmarks", "noxfile.py"]


def check(tool: str, *args: str) -> None:
    if importlib.util.find_spec(tool) is None:
        pytest.skip(f"{tool} is not installed (pip install -e '.[test]')")
    command = [sys.executable, "-m", tool, *args]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, f"`{' '.join(command)}` failed:\n{done.stdout}{done.stderr}"


def test_ruff_check_is_clean():
    check("ruff", "check", *PATHS)


def test_ruff_format_is_clean():
    check("ruff", "format", "--check", *PATHS)


def test_mypy_is_clean():
    # The files and settings are pyproject.toml's [tool.mypy]; its cache (.mypy_cache) speeds reruns.
    check("mypy")
