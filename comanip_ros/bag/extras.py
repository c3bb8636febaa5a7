"""The bag tools' optional dependencies (pip extras): a missing one is a user's error naming the extra.

``--format parquet`` needs pyarrow (the ``parquet`` extra), ``--executor`` needs dask.distributed (the
``dask`` extra). They are imported only when asked for, and checked before any work.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ..exceptions import MissingExtraError


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import ``module`` for ``purpose`` (an option, as the user wrote it); :raises MissingExtraError:
    naming the pip extra that brings it, or the reason an installed one cannot be imported."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise MissingExtraError(
            f"{purpose} needs the Python package '{exc.name or module}': python3 -m pip install "
            f"'comanip_ros[{extra}]' (or -e '.[{extra}]' in a clone)") from exc
    except ImportError as exc:  # installed but unusable here, e.g. a pyarrow built for another numpy
        raise MissingExtraError(f"{purpose} cannot import '{module}': {' '.join(str(exc).split())} "
                                f"(python3 -m pip install 'comanip_ros[{extra}]' picks versions that work "
                                f"together)") from exc


__all__ = ["MissingExtraError", "require"]
