"""Rebuild tests/data/walker/, the trained run the browser test of `ahc play` steers.

A run trained for seconds does not follow a velocity command (its robot stands still at any
v_x), so the test needs a policy that walks: `experiment=quick`'s 450 iterations (about 10 min
on 2 CPU cores) track v_x = 0.5-2 m/s. Only what `ahc play` and `ahc eval` read is kept: the
saved config, the group choices, and the checkpoint's iteration and networks (1 MB instead
of 4). Rebuild it when the networks or the observation layout change:

    ahc train experiment=quick seed=0 run_root=/tmp/walker
    python tests/make_walker.py /tmp/walker/<run>
"""

import pathlib
import shutil
import sys

import torch
from omegaconf import OmegaConf

OUT = pathlib.Path(__file__).resolve().parent / "data" / "walker"


def main(run: pathlib.Path) -> None:
    ckpt = torch.load(run / "checkpoints" / "latest.pt", map_location="cpu", weights_only=False)
    shutil.rmtree(OUT, ignore_errors=True)
    (OUT / ".hydra").mkdir(parents=True)
    (OUT / "checkpoints").mkdir()
    torch.save(
        {"iteration": ckpt["iteration"], "ppo": {"model": ckpt["ppo"]["model"]}},
        OUT / "checkpoints" / "latest.pt",
    )
    cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    cfg.run_root = "runs"  # not the machine's path it was trained into
    OmegaConf.save(cfg, OUT / ".hydra" / "config.yaml")
    choices = OmegaConf.select(OmegaConf.load(run / ".hydra" / "hydra.yaml"), "hydra.runtime.choices")
    choices = {k: v for k, v in choices.items() if not str(k).startswith("hydra")}
    OmegaConf.save(
        OmegaConf.create({"hydra": {"runtime": {"choices": choices}}}), OUT / ".hydra" / "hydra.yaml"
    )
    overrides = [
        o for o in OmegaConf.load(run / ".hydra" / "overrides.yaml") if not o.startswith("run_root=")
    ]
    OmegaConf.save(OmegaConf.create(overrides), OUT / ".hydra" / "overrides.yaml")
    print(f"wrote {OUT} from {run} (iteration {ckpt['iteration']})")


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]))
