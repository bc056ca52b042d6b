"""Copy the committed study report's claims table into the docs that show it.

usage: python benchmarks/device/publish.py [STUDY]   (default results/study)

After `ahc report STUDY`, README.md's and docs/reproduction.md's claims tables must be the
report's (tests/repo/test_results.py checks it). This replaces each doc's table, the lines from its
"| claim (paper) |" header to the next blank line, with the one in STUDY/report/report.md, and
says which docs changed. The prose around the tables is still written by hand.
"""

import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]
DOCS = ("README.md", "docs/reproduction.md")
HEADER = "| claim (paper) |"


def table_span(text: str) -> tuple[int, int]:
    start = text.index(HEADER)
    end = text.find("\n\n", start)
    return start, len(text.rstrip("\n")) if end < 0 else end


def main(argv: list[str]) -> int:
    study = pathlib.Path(argv[0]) if argv else REPO / "results" / "study"
    report = study / "report" / "report.md"
    if not report.is_file() or HEADER not in report.read_text():
        print(f"error: {report} has no claims table: run `ahc report {study}` first")
        return 2
    text = report.read_text()
    start, end = table_span(text)
    table = text[start:end]
    for name in DOCS:
        doc = REPO / name
        old = doc.read_text()
        if HEADER not in old:
            print(f"error: {name} has no claims table to replace")
            return 2
        s, e = table_span(old)
        new = old[:s] + table + old[e:]
        if new != old:
            doc.write_text(new)
        print(f"{name}: {'updated' if new != old else 'already the report’s'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
