"""scipy's linear sum assignment solver, without importing all of ``scipy.optimize``.

``scipy.optimize`` imports its whole toolbox (linprog, shgo, scipy.special...) on import,
about half a second, for the one function the certified bound uses. Its solver is the
extension module ``scipy.optimize._lsap``: it is loaded here under that very name, so that
a later ``import scipy.optimize`` (an HGS job, a user) finds and reuses it. Should a scipy
release lay it out otherwise, the plain import is used.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Callable
from typing import Any

_NAME = "scipy.optimize._lsap"


def _load() -> Callable[..., Any]:
    if _NAME not in sys.modules and "scipy.optimize" not in sys.modules:
        try:
            import scipy

            folder = os.path.join(os.path.dirname(scipy.__file__), "optimize")
            found = importlib.machinery.PathFinder.find_spec("_lsap", [folder])
            if found is not None and found.origin and found.origin.endswith(".so"):
                spec = importlib.util.spec_from_file_location(_NAME, found.origin)
                if spec is not None and spec.loader is not None:
                    module = importlib.util.module_from_spec(spec)
                    spec.loader.exec_module(module)
                    solver = module.linear_sum_assignment
                    sys.modules[_NAME] = module
                    return solver
        except (ImportError, AttributeError, OSError):
            pass
    from scipy.optimize import linear_sum_assignment

    return linear_sum_assignment


linear_sum_assignment = _load()
"""``scipy.optimize.linear_sum_assignment`` (the same function)."""
