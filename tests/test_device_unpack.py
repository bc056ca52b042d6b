"""benchmarks/device/unpack.py: a GPU call's run archives become the study's run folders."""

import gzip
import pathlib
import tarfile

from bench_helpers import load_benchmark

unpack = load_benchmark("device/unpack")


def _call(tmp: pathlib.Path, name: str, files: dict[str, str], gpu: str) -> pathlib.Path:
    """A call's files folder as study.sh leaves it: machine.txt and one archive per run."""
    run, out = tmp / f"{name}-run", tmp / f"{name}-out"
    out.mkdir()
    for rel, text in files.items():
        (run / rel).parent.mkdir(parents=True, exist_ok=True)
        (run / rel).write_text(text)
    with tarfile.open(out / "ahc_s0.tgz", "w:gz") as tar:
        tar.add(run, arcname=".")
    (out / "machine.txt").write_text(
        f"name, memory.total [MiB], driver_version\n{gpu}\ncommit abc\n/tmp/x:\n"
    )
    (out / "warp_cache.txz").write_bytes(b"not a run")
    return out


def test_calls_build_one_run_folder_with_every_calls_machine(tmp_path):
    study = tmp_path / "study"
    first = _call(tmp_path, "c1", {"metrics.csv": "it\n1\n", ".hydra/overrides.yaml": "- seed=0\n"}, "H100")
    second = _call(
        tmp_path,
        "c2",
        {
            "metrics.csv": "it\n1\n2\n",
            "eval/max_speed.csv": "kg,v\n0,3\n",
            ".hydra/overrides.yaml": "- seed=0\n",
        },
        "H200",
    )
    assert unpack.main([str(first), str(study), "--gzip"]) == 0
    assert unpack.main([str(second), str(study), "--gzip"]) == 0
    run = study / "ahc_s0"
    assert sorted(p.name for p in study.iterdir()) == ["ahc_s0"]  # the cache is no run
    assert gzip.decompress((run / "metrics.csv.gz").read_bytes()) == b"it\n1\n2\n"  # the later call wins
    assert not (run / "metrics.csv").exists()
    assert gzip.decompress((run / "eval/max_speed.csv.gz").read_bytes()) == b"kg,v\n0,3\n"
    assert (run / ".hydra/overrides.yaml").read_text() == "- seed=0\n"
    machine = (run / "machine.txt").read_text()
    assert "H100" in machine and "H200" in machine and "/tmp/x" not in machine
    # Same data, same bytes: re-unpacking a call changes nothing git would see.
    before = (run / "metrics.csv.gz").read_bytes()
    assert unpack.main([str(second), str(study), "--gzip"]) == 0
    assert (run / "metrics.csv.gz").read_bytes() == before


def test_the_policy_file_is_kept_and_its_absence_said(tmp_path, capsys):
    study = tmp_path / "study"
    call = _call(tmp_path, "c1", {"metrics.csv": "it\n1\n", "policy.pt": "weights"}, "H100")
    assert unpack.main([str(call), str(study), "--gzip"]) == 0
    assert (study / "ahc_s0" / "policy.pt").read_text() == "weights"
    assert "no policy.pt" not in capsys.readouterr().out
    older = _call(tmp_path, "c2", {"metrics.csv": "it\n1\n"}, "H100")
    assert unpack.main([str(older), str(tmp_path / "old"), "--gzip"]) == 0
    assert "no policy.pt, so no `ahc eval` of it without its checkpoints" in capsys.readouterr().out


def test_a_new_eval_replaces_the_old_one(tmp_path):
    study = tmp_path / "study"
    old = _call(tmp_path, "c1", {"metrics.csv": "it\n", "eval/stale.csv": "x\n"}, "H100")
    new = _call(tmp_path, "c2", {"metrics.csv": "it\n", "eval/fresh.csv": "y\n"}, "H100")
    unpack.main([str(old), str(study)])
    unpack.main([str(new), str(study)])
    assert sorted(p.name for p in (study / "ahc_s0/eval").iterdir()) == ["fresh.csv"]


def test_the_snapshots_are_the_runs_as_it_came_back(tmp_path):
    """A run kept from its checkpoint at 2 after it had logged snapshot 3, then resumed there:
    snapshot 3 of the lost stretch does not stay beside the new run's."""
    study = tmp_path / "study"
    lost = _call(tmp_path, "c1", {f"curriculum/iter_00000{i}.pt": "a" for i in (1, 2, 3)}, "H100")
    resumed = _call(tmp_path, "c2", {f"curriculum/iter_00000{i}.pt": "b" for i in (1, 2)}, "H100")
    unpack.main([str(lost), str(study)])
    unpack.main([str(resumed), str(study)])
    assert sorted(p.name for p in (study / "ahc_s0/curriculum").iterdir()) == [
        "iter_000001.pt",
        "iter_000002.pt",
    ]


def test_a_folder_without_runs_is_one_error_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert unpack.main([str(tmp_path / "empty"), str(tmp_path / "study")]) == 2
    assert unpack.main([str(tmp_path / "missing"), str(tmp_path / "study")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err)
    assert not (tmp_path / "study").exists()


def test_a_stopped_processs_lock_file_is_not_unpacked(tmp_path):
    """A call's deadline can stop `ahc eval` before it removes RUN/.ahc.lock: the file names a PID
    of the GPU machine, and results/ must not carry it."""
    study = tmp_path / "study"
    call = _call(tmp_path, "c1", {"metrics.csv": "it\n1\n", ".ahc.lock": "ahc eval 1234\n"}, "H200")
    assert unpack.main([str(call), str(study), "--gzip"]) == 0
    assert (study / "ahc_s0" / "metrics.csv.gz").exists()
    assert not (study / "ahc_s0" / ".ahc.lock").exists()


def test_a_kept_run_goes_to_the_hold_folder_replacing_its_older_parts(tmp_path, capsys):
    """--hold: the archive and portable-checkpoint parts of a run a call kept land where
    `study.sh restore:` reads them; a run without parts is not held; machine.txt takes the GPU
    and commit lines, never du's line for Warp's cache."""
    study, hold = tmp_path / "study", tmp_path / "hold"
    first = _call(tmp_path, "c1", {"metrics.csv": "it\n1\n"}, "H100")
    assert unpack.main([str(first), str(study), "--hold", str(hold)]) == 0
    assert not hold.exists()
    kept = _call(tmp_path, "c2", {"metrics.csv": "it\n1\n2\n"}, "H100")
    hold.mkdir()
    (hold / "ahc_s0.ckpt.02").write_bytes(b"older")
    for i, part in enumerate([b"one", b"two"]):
        (kept / f"ahc_s0.ckpt.{i:02d}").write_bytes(part)
    (kept / "machine.txt").write_text(
        "name, memory.total [MiB], driver_version\nH100\n21M\t/root/.cache/warp\n"
    )
    assert unpack.main([str(kept), str(study), "--hold", str(hold)]) == 0
    assert sorted(p.name for p in hold.iterdir()) == ["ahc_s0.ckpt.00", "ahc_s0.ckpt.01", "ahc_s0.tgz"]
    assert (hold / "ahc_s0.ckpt.01").read_bytes() == b"two"
    assert (hold / "ahc_s0.tgz").read_bytes() == (kept / "ahc_s0.tgz").read_bytes()
    assert "cache/warp" not in (study / "ahc_s0" / "machine.txt").read_text()
