"""Shared test set-up: offline Menagerie, few threads, no GPU assumptions."""

import os
import pathlib

import pytest
import torch

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED_MENAGERIE = ROOT.parent / "shared" / "menagerie"

# The Menagerie loading path must never touch the network in tests (DEVELOPERS.md).
if "MENAGERIE_ROOT" not in os.environ and SHARED_MENAGERIE.is_dir():
    os.environ["MENAGERIE_ROOT"] = str(SHARED_MENAGERIE)

torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))


@pytest.fixture
def menagerie_root() -> pathlib.Path:
    root = os.environ.get("MENAGERIE_ROOT")
    if not root or not pathlib.Path(root, "unitree_go2").is_dir():
        pytest.fail("MENAGERIE_ROOT must point at an offline copy holding unitree_go2/ (../shared/menagerie)")
    return pathlib.Path(root)
