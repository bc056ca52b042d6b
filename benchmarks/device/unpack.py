"""A study run's results, brought back by study.sh in stretches, into one run folder here.

usage: python benchmarks/device/unpack.py FILES_AT DEST [--gzip]

FILES_AT is a call's files folder (run.tgz, metrics.csv, machine.txt, eval.tgz after EVAL=1).
Later calls overwrite what earlier ones gave (a resumed run's metrics.csv holds all its
iterations). DEST/machine.txt keeps each call's GPU and commit lines, so the results say where
and from which code they came. ``--gzip`` leaves metrics.csv and the eval CSVs compressed (what
results/ commits: every checkout carries them to the GPU machine; `ahc report` reads either).
"""

import argparse
import gzip
import pathlib
import shutil
import sys
import tarfile


def _extract(archive: pathlib.Path, dest: pathlib.Path) -> None:
    with tarfile.open(archive) as tar:
        tar.extractall(dest, filter="data")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", type=pathlib.Path)
    p.add_argument("dest", type=pathlib.Path)
    p.add_argument("--gzip", action="store_true", help="compress metrics.csv and eval/*.csv")
    a = p.parse_args(argv)
    if not a.files.is_dir():
        print(f"error: {a.files}: not a folder", file=sys.stderr)
        return 2
    found = [n for n in ("run.tgz", "metrics.csv", "eval.tgz") if (a.files / n).is_file()]
    if not found:
        print(
            f"error: {a.files}: no run.tgz, metrics.csv or eval.tgz (not a study.sh call?)", file=sys.stderr
        )
        return 2
    a.dest.mkdir(parents=True, exist_ok=True)
    if "run.tgz" in found:
        _extract(a.files / "run.tgz", a.dest)
    if "metrics.csv" in found:
        shutil.copyfile(a.files / "metrics.csv", a.dest / "metrics.csv")
    if "eval.tgz" in found:
        shutil.rmtree(a.dest / "eval", ignore_errors=True)
        _extract(a.files / "eval.tgz", a.dest)
    if a.gzip:
        for f in [a.dest / "metrics.csv", *sorted((a.dest / "eval").glob("*.csv"))]:
            if f.is_file():
                # mtime 0: the same data gives the same bytes, so git sees no change.
                f.with_name(f.name + ".gz").write_bytes(gzip.compress(f.read_bytes(), mtime=0))
                f.unlink()
    machine = a.files / "machine.txt"
    if machine.is_file():
        head = [line for line in machine.read_text().splitlines()[:3] if not line.startswith("/")]
        with open(a.dest / "machine.txt", "a") as f:
            f.write("\n".join(head) + "\n")
    print(f"{a.dest}: {', '.join(found)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
