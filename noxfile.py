"""nox sessions: `nox -s tests`, `nox -s lint`, `nox -s bench`."""

import nox

nox.options.sessions = ["lint", "tests"]
# The CPU wheel of torch lies on this machine's disk; a bare `torch` would pull a CUDA build.
TORCH = "torch==2.13.0"


@nox.session
def tests(session: nox.Session) -> None:
    session.install(TORCH)
    session.install("-e", ".[test,sweep]")
    # The README's command; `nox -s tests -- tests/test_x.py` runs one file, still in parallel.
    session.run("python", "-m", "pytest", "-q", "-n", "auto", "--maxprocesses=8", *session.posargs)


@nox.session
def lint(session: nox.Session) -> None:
    """.pre-commit-config.yaml's hooks (ruff check, ruff format --check, mypy) on every file."""
    # mypy reads the installed package's dependencies (torch, numpy, omegaconf) for their types.
    session.install(TORCH)
    session.install("-e", ".[lint]")
    session.run("pre-commit", "run", "--all-files", "--show-diff-on-failure")


@nox.session
def bench(session: nox.Session) -> None:
    """Every benchmark in benchmarks/, each printing a table and writing JSON under runs/bench/."""
    session.install(TORCH)
    session.install("-e", ".")
    session.run("python", "benchmarks/run_all.py", *session.posargs)
