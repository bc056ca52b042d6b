"""Repository contracts: CI runs exactly the README's test command; conf ships with the package."""

import pathlib
import re

import ahc

ROOT = pathlib.Path(__file__).resolve().parents[2]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    setup = text.split("## Set-up", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return [ln.strip() for ln in setup.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def test_readme_has_two_setup_commands_and_ci_runs_the_test_one():
    main, tests = readme_commands()
    assert "ahc train" in main
    assert "pytest" in tests
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in [ln.strip() for ln in ci], ".ci/run must run exactly the README's test command"
    assert any(re.search(r"pip install (-q )?torch==2\.13\.0", ln) for ln in ci)


def test_conf_is_found_through_the_package():
    import importlib.resources

    from hydra.core.config_store import ConfigStore

    # A group is a folder of conf/ or a dataclass in Hydra's ConfigStore, which importing the
    # package (as Hydra does to read it) registers.
    conf = importlib.resources.files("ahc.conf")
    assert conf.joinpath("config.yaml").is_file()
    stored = ConfigStore.instance().repo
    for group in ("curriculum", "payload", "gate", "robot", "actuator", "sim", "env", "algo", "experiment"):
        assert conf.joinpath(group).is_dir() or group in stored, group
    assert pathlib.Path(ahc.__file__).parent.name == "ahc"


# Files that are not in this repository: no test and no message may send a reader to them.
OUTSIDE = re.compile(r"\bSPEC\b|DEVELOPERS\.md")


def test_no_test_or_message_refers_to_files_outside_the_repo():
    # Every line of the package (messages, docstrings, comments) and of the tests.
    files = [*sorted((ROOT / "tests").rglob("*.py")), *sorted((ROOT / "ahc").rglob("*.py"))]
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in files
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if OUTSIDE.search(line) and p.name != "test_repo.py"
    ]
    assert not hits, hits


def test_configs_docs_and_benchmarks_refer_only_to_files_in_the_repo():
    texts = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    texts += sorted((ROOT / "conf").rglob("*.yaml")) + sorted((ROOT / "benchmarks").rglob("*.*"))
    texts = [p for p in texts if p.suffix in {".md", ".yaml", ".py", ".sh"}]
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in texts
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not hits, hits
    # Every docs/ page that code, configs or docs point to exists.
    sources = texts + sorted((ROOT / "ahc").rglob("*.py")) + sorted((ROOT / "tests").rglob("*.py"))
    missing = {
        f"{p.relative_to(ROOT)}: {m}"
        for p in sources
        for m in re.findall(r"docs/[\w-]+\.md", p.read_text())
        if not (ROOT / m).is_file()
    }
    assert not missing, sorted(missing)


def _section_names(page: pathlib.Path) -> set[str]:
    """A page's headings and bold paragraph leads, each also cut before any " (", ":" or ","."""
    if not page.is_file():
        return set()
    text = page.read_text()
    names = re.findall(r"^#+\s+(.+?)\s*$", text, re.M) + re.findall(r"\*\*([^*]+?)[.:]?\*\*", text)
    return {
        cut.casefold() for n in names for cut in (n, *(n[: m.start()] for m in re.finditer(r" \(|:|,", n)))
    }


# A docs page's path, then a section's name in quotes (which may wrap across comment lines).
CITED_SECTION = re.compile(r'(docs/[\w-]+\.md)`?[,;:]? \(?"([^"]+)"')


def test_cited_sections_of_the_docs_exist():
    # Code, configs, tests and docs name a section as the page titles it now: a heading or a bold lead.
    sources = [
        ROOT / "README.md",
        *sorted((ROOT / "docs").glob("*.md")),
        *sorted((ROOT / "tests").rglob("*.py")),
    ]
    sources += sorted((ROOT / "ahc").rglob("*.py")) + sorted((ROOT / "conf").rglob("*.yaml"))
    sources += [p for p in sorted((ROOT / "benchmarks").rglob("*.*")) if p.suffix in {".md", ".py", ".sh"}]
    cited = [
        (p.relative_to(ROOT), page, " ".join(re.sub(r"\n\s*#?", " ", quoted).split()))
        for p in sources
        for page, quoted in CITED_SECTION.findall(p.read_text())
    ]
    assert len(cited) > 30, "the pattern finds the citations"
    stale = [c for c in cited if c[2].casefold() not in _section_names(ROOT / c[1])]
    assert not stale, stale
