"""Copy the committed study reports' claims into the docs that show them.

usage: python benchmarks/device/publish.py [STUDY]   (default results/study)

After `ahc report STUDY`, README.md's and docs/reproduction.md's claims tables must be the
report's (tests/repo/test_results.py checks it). This replaces each doc's table, the lines from its
"| claim (paper) |" header to the next blank line, with the one in STUDY/report/report.md, and
says which docs changed. Where both studies have a report, docs/reproduction.md's table of
the two side by side (from its "| claim | paper | study 1" header) is rebuilt from their
claims.csv files as well. The prose around the tables is still written by hand.
"""

import csv
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]
DOCS = ("README.md", "docs/reproduction.md")
HEADER = "| claim (paper) |"
# The two studies beside the paper: (label, folder under the repository).
STUDIES = (("study 1 (ideal PD)", "results/study"), ("study 2 (actuator network)", "results/study_v2"))
BESIDE_DOC = "docs/reproduction.md"
BESIDE_HEADER = "| claim | paper | study 1"


def table_span(text: str, header: str = HEADER) -> tuple[int, int]:
    start = text.index(header)
    end = text.find("\n\n", start)
    return start, len(text.rstrip("\n")) if end < 0 else end


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _study_cell(row: dict | None) -> str:
    if row is None:
        return "–"
    if row["ours"] in ("", "–"):  # no runs for it yet: the verdict alone ("not run")
        return row["verdict"]
    return f"{row['ours']} ({row['seeds']}; **{row['verdict']}**)"


def beside_table(root: pathlib.Path = REPO) -> str | None:
    """Each claim with the paper's number and each study's (ours; runs; verdict), or None while
    a study has no report. Claims keep the first study's order; one a study lacks shows "–"."""
    claims = []
    for _, folder in STUDIES:
        path = root / folder / "report" / "claims.csv"
        if not path.is_file():
            return None
        with path.open(newline="") as f:
            claims.append({row["claim"]: row for row in csv.DictReader(f)})
    order = list(claims[0]) + [c for c in claims[1] if c not in claims[0]]
    head = "| claim | paper | " + " | ".join(label for label, _ in STUDIES) + " |"
    lines = [head, "|" + "---|" * (2 + len(STUDIES))]
    for claim in order:
        paper = next(c[claim]["paper"] for c in claims if claim in c)
        cells = [_study_cell(c.get(claim)) for c in claims]
        lines.append("| " + " | ".join(_cell(x) for x in (claim, paper, *cells)) + " |")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    study = pathlib.Path(argv[0]) if argv else REPO / "results" / "study"
    report = study / "report" / "report.md"
    if not report.is_file() or HEADER not in report.read_text():
        print(f"error: {report} has no claims table: run `ahc report {study}` first")
        return 2
    text = report.read_text()
    start, end = table_span(text)
    table = text[start:end]
    beside = beside_table()
    for name in DOCS:
        doc = REPO / name
        old = doc.read_text()
        if HEADER not in old:
            print(f"error: {name} has no claims table to replace")
            return 2
        s, e = table_span(old)
        new = old[:s] + table + old[e:]
        if name == BESIDE_DOC and beside is not None:
            if BESIDE_HEADER not in new:
                print(f"error: {name} has no table of the studies side by side to replace")
                return 2
            s, e = table_span(new, BESIDE_HEADER)
            new = new[:s] + beside + new[e:]
        if new != old:
            doc.write_text(new)
        print(f"{name}: {'updated' if new != old else 'already the report’s'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
