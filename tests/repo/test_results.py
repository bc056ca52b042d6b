"""The published study numbers are what the code computes from the committed runs.

Every ``results/<study>/`` holds run folders (their lightweight results) and the report
`ahc report results/<study>` wrote from them in ``report/``. Rebuilding the report from the
runs must give the same tables and report.md, byte for byte; the figures must exist with the
same size (their pixels depend on the installed fonts).
"""

import dataclasses
import pathlib
import shutil
import subprocess

import pytest
from bench_helpers import load_benchmark

from ahc.config import compose
from ahc.report.build import build_report
from ahc.report.settings import ReportSettings

REPO = pathlib.Path(__file__).resolve().parents[2]
publish = load_benchmark("device/publish")
STUDIES = sorted(p.parent.parent.name for p in (REPO / "results").glob("*/report/report.md"))


def _png_size(path: pathlib.Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


@pytest.mark.skipif(not STUDIES, reason="no study results committed under results/ yet")
@pytest.mark.parametrize("study", STUDIES)
def test_the_committed_report_is_what_the_committed_runs_give(study, tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)  # report.md names the folder as `ahc report results/<study>` did
    committed = pathlib.Path("results", study, "report")
    defaults = compose([], check=False)
    settings = dataclasses.replace(ReportSettings.from_config(defaults), out=str(tmp_path / "report"))
    rep = build_report(pathlib.Path("results", study), settings, defaults=defaults)
    made = {f.name for f in rep.files}
    assert made == {f.name for f in committed.iterdir()}, "the same files"
    for name in sorted(made):
        new, old = rep.out / name, committed / name
        if name.endswith(".png"):
            assert _png_size(new) == _png_size(old), name
        else:
            assert new.read_text() == old.read_text(), (
                f"{committed / name} is not what the runs give: rerun `ahc report results/{study}`"
            )


def _claims_table(text: str) -> str:
    """The table publish.py copies: from its "| claim (paper) |" header to the next blank line."""
    start, end = publish.table_span(text)
    return text[start:end]


@pytest.mark.skipif("study" not in STUDIES, reason="the study's results are not committed yet")
@pytest.mark.parametrize("doc", ["README.md", "docs/reproduction.md"])
def test_the_docs_show_the_committed_claims(doc):
    # The published verdicts are the report's: a doc left behind after new runs fails here.
    report = (REPO / "results/study/report/report.md").read_text()
    assert _claims_table((REPO / doc).read_text()) == _claims_table(report), (
        f"{doc}: run python benchmarks/device/publish.py"
    )


@pytest.mark.skipif(publish.beside_table() is None, reason="not both studies' reports are committed")
def test_the_reproduction_page_sets_both_studies_beside_the_paper():
    text = (REPO / publish.BESIDE_DOC).read_text()
    s, e = publish.table_span(text, publish.BESIDE_HEADER)
    assert text[s:e] == publish.beside_table(), (
        "docs/reproduction.md: run python benchmarks/device/publish.py"
    )


STUDY_RUNS = sorted((REPO / "results/study").glob("*_s[0-9]"))


@pytest.mark.skipif(not STUDY_RUNS, reason="the study's runs are not committed")
@pytest.mark.parametrize("run", STUDY_RUNS, ids=lambda p: p.name)
def test_the_study_preset_still_composes_what_the_first_studys_runs_ran(run):
    """experiment=study pins the first study's Elo update and gate: with a run's overrides it
    composes that run's curriculum, gate, payload and success settings, and the keys added since
    resolve to what the run did (K 64 every iteration; one γ_en on the per-step mean; c as set)."""
    import dataclasses

    from omegaconf import OmegaConf

    from ahc.curriculum.factory import elo_schedule, stage_win_rate
    from ahc.curriculum.gate import GateParams

    saved = OmegaConf.load(run / ".hydra" / "config.yaml")
    overrides = [
        o
        for o in OmegaConf.load(run / ".hydra" / "overrides.yaml")
        if not o.startswith(("run_root=", "resume="))
    ]
    cfg = compose(overrides)
    for section in ("curriculum", "gate", "payload", "success", "commands"):
        old, new = OmegaConf.to_container(saved[section]), OmegaConf.to_container(cfg[section])
        if dataclasses.is_dataclass(OmegaConf.get_type(cfg[section])):
            # A key its option lacks was carried unread (the study's Eq 10 window on WTW's
            # payload=fixed): a typed option has every key that is read.
            old = {k: v for k, v in old.items() if k in new}
        assert {k: new.get(k) for k in old} == old, section
    if cfg.curriculum.name == "elo":
        assert elo_schedule(cfg.curriculum, cfg) == (64.0, 1)
    # Under `fixed` thresholds the `follow` rule's settings are not read.
    unread = ("reject_share", "follow_segments", "follow_min_segments", "follow_bins")
    gate = GateParams.from_cfg(cfg)
    assert gate.threshold == "fixed"
    assert dataclasses.replace(gate, **{k: getattr(GateParams, k) for k in unread}) == GateParams.from_cfg(
        saved
    )
    if cfg.payload.name == "staged":
        assert stage_win_rate(cfg) == saved.payload.advance.win_rate


# The second study's settings commit (docs/reproduction.md, "The second study: settings").
STUDY_V2_SETTINGS = "89a6fdb"
STUDY_V2_RUNS = sorted((REPO / "results/study_v2").glob("*_s[0-9]"))


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True)


@pytest.mark.skipif(not STUDY_V2_RUNS, reason="no run of the second study is committed")
@pytest.mark.parametrize("run", STUDY_V2_RUNS, ids=lambda p: p.name)
def test_every_second_study_call_ran_code_of_its_settings_commit_or_later(run):
    """Issue 35's rule: no run of the study from code older than its fixed settings. Each call's
    commit in the run's machine.txt descends from the settings commit."""
    from ahc.report.discovery import Machine

    if shutil.which("git") is None or _git("cat-file", "-e", f"{STUDY_V2_SETTINGS}^{{commit}}").returncode:
        pytest.skip("no git history here to compare commits in")
    machine = Machine.read(run / "machine.txt")
    assert machine is not None and machine.commits, f"{run}/machine.txt names no commit"
    for commit in machine.commits:
        assert _git("merge-base", "--is-ancestor", STUDY_V2_SETTINGS, commit).returncode == 0, (
            f"{run.name}: commit {commit} is not {STUDY_V2_SETTINGS} or a later one"
        )
