"""Study runs brought back by study.sh, each into its run folder here.

usage: python benchmarks/device/unpack.py FILES_AT STUDY [--gzip]

FILES_AT is a call's files folder: one VARIANT_sSEED.tgz per run the call touched (the run
folder less checkpoints and TensorBoard events: with policy.pt, the policy alone, which
results/ keeps so that `ahc eval STUDY/RUN` works on a fresh clone) and machine.txt. Each archive goes to
STUDY/VARIANT_sSEED/; a later call's archive of the same run overwrites what an earlier one gave
(a resumed run's metrics.csv holds all its iterations). Each run's machine.txt keeps every
call's GPU and commit lines, so the results say where and from which code they came.
``--gzip`` leaves metrics.csv and the eval CSVs compressed (what results/ commits: every
checkout carries them to the GPU machine; `ahc report` reads either). ``--hold DIR``: a run
whose portable checkpoint came back (VARIANT_sSEED.ckpt.NN, KEEP_CKPT or keep:) also has its
archive and parts copied to DIR, replacing older ones: what `study.sh restore:` reads there.
"""

import argparse
import gzip
import os
import pathlib
import re
import shutil
import sys
import tarfile

RUN = re.compile(r"^[a-z0-9_]+_s\d+\.tgz$")


def _unpack(archive: pathlib.Path, dest: pathlib.Path, machine: list[str], compress: bool) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    with tarfile.open(archive) as tar:
        # A new eval replaces the old; the curriculum snapshots are the run's as it is now (a
        # run resumed from an older checkpoint dropped those past it).
        for folder in ("eval", "curriculum"):
            if any(m.name.lstrip("./").startswith(f"{folder}/") for m in tar.getmembers()):
                shutil.rmtree(dest / folder, ignore_errors=True)
        # A run's lock file (ahc.rundir.RunLock) of a process the call's deadline stopped: it
        # names a PID of the GPU machine and locks nothing here.
        members = [m for m in tar.getmembers() if os.path.normpath(m.name) != ".ahc.lock"]
        tar.extractall(dest, members=members, filter="data")
    if compress:
        for f in [dest / "metrics.csv", *sorted((dest / "eval").glob("*.csv"))]:
            if f.is_file():
                # mtime 0: the same data gives the same bytes, so git sees no change.
                f.with_name(f.name + ".gz").write_bytes(gzip.compress(f.read_bytes(), mtime=0))
                f.unlink()
    if machine:
        with open(dest / "machine.txt", "a") as f:
            f.write("\n".join(machine) + "\n")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", type=pathlib.Path)
    p.add_argument("study", type=pathlib.Path)
    p.add_argument("--gzip", action="store_true", help="compress metrics.csv and eval/*.csv")
    p.add_argument("--hold", type=pathlib.Path, help="copy kept runs' archives and checkpoint parts here")
    a = p.parse_args(argv)
    if not a.files.is_dir():
        print(f"error: {a.files}: not a folder", file=sys.stderr)
        return 2
    runs = sorted(f for f in a.files.iterdir() if RUN.match(f.name))
    if not runs:
        print(f"error: {a.files}: no VARIANT_sSEED.tgz (not a study.sh call?)", file=sys.stderr)
        return 2
    machine = a.files / "machine.txt"
    head = machine.read_text().splitlines()[:3] if machine.is_file() else []
    # GPU and commit lines; not du's "SIZE<TAB>/path" of Warp's cache, nor a bare path.
    head = [line for line in head if not line.startswith("/") and "\t/" not in line]
    for archive in runs:
        dest = a.study / archive.name.removesuffix(".tgz")
        _unpack(archive, dest, head, a.gzip)
        print(f"{dest}: {', '.join(sorted(p.name for p in dest.iterdir()))}")
        if (dest / "metrics.csv.gz").is_file() or (dest / "metrics.csv").is_file():
            if not (dest / "policy.pt").is_file():  # trained before policy.pt, or not yet checkpointed
                print(f"note: {dest}: no policy.pt, so no `ahc eval` of it without its checkpoints")
        parts = sorted(a.files.glob(archive.name.replace(".tgz", ".ckpt.[0-9]*")))
        if a.hold and parts:
            a.hold.mkdir(parents=True, exist_ok=True)
            for old in [*a.hold.glob(archive.name.replace(".tgz", ".ckpt.*")), a.hold / archive.name]:
                old.unlink(missing_ok=True)  # a read-only copy (FILES_AT's are) is replaced too
            for f in [archive, *parts]:
                shutil.copyfile(f, a.hold / f.name)
            print(f"{a.hold}: {archive.name} and {len(parts)} checkpoint part(s), for restore:")
    return 0


if __name__ == "__main__":
    sys.exit(main())
