"""The cycle's compiled kernel (``_cycle_kernel.c``, plain C on Python's buffer protocol): found, checked to
be a build of the interface this package is written for, or None; and that check for every kernel of the
package (the zonotope's, :mod:`comanip_ros.feasible.kernel`, too).

``setup.py`` builds it where a C compiler and Python's headers are; it is optional. Without it (or with a
stale build, which is not used and warned about) :class:`~comanip_ros.core.analyzer.ManipulabilityAnalyzer`
runs its numpy code, which gives the same results to round-off at a higher cost (docs/speed.md).
"""

from __future__ import annotations

import importlib
import warnings
from types import ModuleType
from typing import Optional

#: The compiled kernel's interface version this module is written for (``VERSION`` in the C file).
KERNEL_VERSION = 2


def usable_build(kernel: Optional[ModuleType], version: int, what: str) -> Optional[ModuleType]:
    """``kernel`` if it is a build of interface ``version``, else None with a warning naming ``what`` (a
    stale build left in place by an older install: its functions take other arguments)."""
    if kernel is None or getattr(kernel, "VERSION", None) == version:
        return kernel
    warnings.warn(f"comanip_ros: {getattr(kernel, '__file__', kernel)} is a build of another version of {what}: it "
                  f"is not used (the numpy code is, which is slower); rebuild the package (pip install, colcon "
                  f"build)", RuntimeWarning, stacklevel=3)
    return None


def load(module: str, version: int, what: str) -> Optional[ModuleType]:
    """The compiled kernel ``module`` if it is built and a build of interface ``version`` (else None: the
    numpy code alone, the same results). Imported by name: it has no Python source a type checker reads."""
    try:
        kernel = importlib.import_module(module)
    except ImportError:  # not built (no C compiler at the install)
        return None
    return usable_build(kernel, version, what)


#: The kernel's module, and what its warnings call it.
_MODULE, _WHAT = "comanip_ros.core._cycle_kernel", "the cycle kernel"


def usable(kernel: Optional[ModuleType]) -> Optional[ModuleType]:
    """``kernel`` if it is a build of the cycle kernel's interface this module is written for, else None."""
    return usable_build(kernel, KERNEL_VERSION, _WHAT)


_kernel = load(_MODULE, KERNEL_VERSION, _WHAT)

#: The kernel module, or None: the numpy code alone.
kernel = _kernel


def compiled() -> bool:
    """Whether the cycle's compiled kernel is in use (else the analyzer's numpy code, the same results)."""
    return kernel is not None


def takes(rows: int, nv: int) -> bool:
    """Whether the kernel is in use and takes ``rows`` contact rows (at least one) of a robot of ``nv`` DoF
    (its bounds: the sizes of its work arrays)."""
    return kernel is not None and 0 < rows <= kernel.MAX_ROWS and nv <= kernel.MAX_NV


__all__ = ["KERNEL_VERSION", "compiled", "kernel", "load", "takes", "usable", "usable_build"]
