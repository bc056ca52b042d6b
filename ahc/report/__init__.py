"""`ahc report`: a folder of runs → the paper's tables (CSV), figures (PNG) and report.md.

Names load on first use, so that validating a config (which imports ``ahc.report.settings``)
stays light; the modules and what each holds: `docs/design.md` §10.
"""

import importlib

_EXPORTS = {
    "build_report": "build",
    "print_summary": "build",
    "Report": "build",
    "ReportSettings": "settings",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'ahc.report' has no attribute {name!r}")
    return getattr(importlib.import_module(f"ahc.report.{_EXPORTS[name]}"), name)
