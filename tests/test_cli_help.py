"""The CLI's own help and conveniences: shell completion, examples that run, hints that print whole."""

import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

from ahc.cli import main

AHC = pathlib.Path(sys.executable).with_name("ahc")  # the console script: completion needs its name


def help_text(capsys, *command) -> str:
    with pytest.raises(SystemExit):
        main([*command, "--help"])
    return " ".join(capsys.readouterr().out.split())


@pytest.mark.skipif(not AHC.is_file(), reason="the ahc console script is not installed")
@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_install_completion_installs_typers_bash_completion(tmp_path):
    # Typed at a bash prompt: Typer finds the shell among ahc's parent processes.
    env = {**os.environ, "HOME": str(tmp_path)}
    cmd = ["bash", "-c", f"'{AHC}' --install-completion; exit $?"]  # no exec: bash stays the parent
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    script = tmp_path / ".bash_completions" / "ahc.sh"
    assert script.is_file() and "source" in (tmp_path / ".bashrc").read_text()
    # What the installed script asks ahc when <Tab> follows `ahc tr`:
    env = {**os.environ, "_AHC_COMPLETE": "complete_bash", "COMP_WORDS": "ahc tr", "COMP_CWORD": "1"}
    proc = subprocess.run([AHC], env=env, capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["train"], proc.stdout + proc.stderr


def test_show_help_examples_are_keys_that_exist(capsys):
    examples = re.findall(r"`ahc show([^`]*)`", help_text(capsys, "show"))
    assert len(examples) >= 3, examples
    for example in examples:
        with pytest.raises(SystemExit) as exc:
            main(["show", *example.split()])
        assert exc.value.code in (0, None), (example, capsys.readouterr().err)


def test_export_help_keeps_the_extras_brackets(capsys):
    assert 'pip install -e ".[export]"' in help_text(capsys, "export")
