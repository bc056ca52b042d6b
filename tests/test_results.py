"""The published study numbers are what the code computes from the committed runs.

Every ``results/<study>/`` holds run folders (their lightweight results) and the report
`ahc report results/<study>` wrote from them in ``report/``. Rebuilding the report from the
runs must give the same tables and report.md, byte for byte; the figures must exist with the
same size (their pixels depend on the installed fonts).
"""

import dataclasses
import pathlib

import pytest
from bench_helpers import load_benchmark

from ahc.config import compose
from ahc.report.build import build_report
from ahc.report.settings import ReportSettings

REPO = pathlib.Path(__file__).resolve().parents[1]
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
