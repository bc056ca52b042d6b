"""Run every CPU benchmark (and the GPU one when CUDA is present); tables on stdout, JSON files.

python benchmarks/run_all.py [--out runs/bench]
"""

from __future__ import annotations

import argparse
import pathlib
import runpy
import sys

HERE = pathlib.Path(__file__).resolve().parent
CPU = ("curriculum", "sim_cpu", "ppo")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/bench"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    names = list(CPU)
    try:
        import torch

        if torch.cuda.is_available():
            names.append("sim_gpu")
    except ImportError:
        pass
    for name in names:
        print(f"\n== {name} ==", flush=True)
        sys.argv = [str(HERE / f"{name}.py"), "--json", str(args.out / f"{name}.json")]
        runpy.run_path(str(HERE / f"{name}.py"), run_name="__main__")


if __name__ == "__main__":
    main()
