"""Scripts under benchmarks/ (not a package) imported by path, for their tests."""

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load_benchmark(path: str):
    """The module of ``benchmarks/<path>.py``, e.g. ``load_benchmark("device/unpack")``."""
    spec = importlib.util.spec_from_file_location(pathlib.Path(path).name, ROOT / "benchmarks" / f"{path}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
