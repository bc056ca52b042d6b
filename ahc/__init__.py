"""ahc — the Agile Hauler Curriculum toolkit for Unitree Go2 payload locomotion."""

__version__ = "0.1.0"


def _expose_source_conf() -> None:
    """Make ``conf/`` importable as ``ahc.conf`` when running from a source tree.

    An install maps the top-level ``conf/`` to the package ``ahc.conf`` (pyproject's
    package-dir). Run from a checkout on PYTHONPATH without installing (as on the GPU machine,
    which has no package index), that mapping is missing; point ``ahc.conf`` at ``conf/`` here.
    """
    import importlib.util
    import pathlib
    import sys

    if "ahc.conf" in sys.modules or importlib.util.find_spec("ahc.conf") is not None:
        return
    conf = pathlib.Path(__file__).resolve().parent.parent / "conf"
    if not (conf / "__init__.py").is_file():
        return
    spec = importlib.util.spec_from_file_location(
        "ahc.conf", conf / "__init__.py", submodule_search_locations=[str(conf)]
    )
    assert spec is not None and spec.loader is not None  # a file location always gives both
    module = importlib.util.module_from_spec(spec)
    sys.modules["ahc.conf"] = module
    spec.loader.exec_module(module)
    globals()["conf"] = module


_expose_source_conf()
