"""`ahc report`: a folder of runs → the paper's tables (CSV), figures (PNG) and report.md.

Modules: ``discovery`` (finding and loading runs), ``variants`` (grouping and naming),
``aggregate`` (pandas tables), ``figures`` (matplotlib), ``markdown`` (report.md), ``build``
(the whole pipeline and the terminal summary), ``paper`` (the paper's numbers). Names load on
first use, so that validating a config (which imports ``ahc.report.settings``) stays light.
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
