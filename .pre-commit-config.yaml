# `pre-commit install` runs these on each commit; `nox -s lint` runs them on every file.
# Local hooks run the ruff and mypy installed beside the package (pyproject.toml's lint extra pins
# them), so they work offline and agree with tests/repo/test_lint.py, which runs the same commands.
repos:
  - repo: local
    hooks:
      # The whole tree, not the staged files: the same paths as tests/repo/test_lint.py's PATHS.
      - id: ruff-check
        name: ruff check
        entry: ruff check ahc tests benchmarks noxfile.py
        language: system
        types_or: [python, pyi]
        pass_filenames: false
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check ahc tests benchmarks noxfile.py
        language: system
        types_or: [python, pyi]
        pass_filenames: false
      # mypy with no arguments checks what [tool.mypy] names (the package), however few files changed.
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
