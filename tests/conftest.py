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

# Intra-op threads make small torch ops ~100x slower on these 2-core machines (measured):
# the simulator owns the cores, torch runs on one.
torch.set_num_threads(1)


@pytest.fixture
def menagerie_root() -> pathlib.Path:
    root = os.environ.get("MENAGERIE_ROOT")
    if not root or not pathlib.Path(root, "unitree_go2").is_dir():
        pytest.fail("MENAGERIE_ROOT must point at an offline copy holding unitree_go2/ (../shared/menagerie)")
    return pathlib.Path(root)
