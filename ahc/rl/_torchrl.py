"""The TorchRL / tensordict names this layer uses, imported without spurious warnings.

TorchRL 0.15 warns at import on torch 2.11 and 2.12 ("TorchRL support for torch<2.13 … is
deprecated"), versions it still supports and that pyproject allows (the GPU image has 2.11).
It first installs its own ``once`` filter for its DeprecationWarnings, in front of any filter
set before the import, so the import runs under ``catch_warnings(record=True)`` instead: that
one message is dropped, every other warning raised during the import is re-issued as it came.
"""

import re
import warnings

_SPURIOUS = re.compile(r"TorchRL support for torch<2\.13")

with warnings.catch_warnings(record=True) as _caught:
    from tensordict import TensorDict
    from tensordict.nn import ProbabilisticTensorDictModule
    from torchrl.modules import IndependentNormal, ValueOperator
    from torchrl.objectives import ClipPPOLoss
    from torchrl.objectives.value.functional import generalized_advantage_estimate

for _w in _caught:
    if not _SPURIOUS.match(str(_w.message)):
        warnings.warn_explicit(_w.message, _w.category, _w.filename, _w.lineno, source=_w.source)

__all__ = [
    "ClipPPOLoss",
    "IndependentNormal",
    "ProbabilisticTensorDictModule",
    "TensorDict",
    "ValueOperator",
    "generalized_advantage_estimate",
]
