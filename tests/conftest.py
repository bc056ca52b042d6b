"""Shared test set-up: offline Menagerie, few threads, no GPU assumptions."""

import os
import pathlib

import torch

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED_MENAGERIE = ROOT.parent / "shared" / "menagerie"

# The copy CI lays beside the checkout keeps the Menagerie tests offline; without it they use
# the download cache or the network, or skip (tests/menagerie.py).
if "MENAGERIE_ROOT" not in os.environ and SHARED_MENAGERIE.is_dir():
    os.environ["MENAGERIE_ROOT"] = str(SHARED_MENAGERIE)

# Intra-op threads make small torch ops ~100x slower on these 2-core machines (measured):
# the simulator owns the cores, torch runs on one.
torch.set_num_threads(1)
