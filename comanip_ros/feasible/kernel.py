"""The zonotope's compiled kernel (``_zonotope_kernel.c``, plain C on Python's buffer protocol): found,
checked to be a build of the interface this package is written for, or None.

``setup.py`` builds it where a C compiler and Python's headers are; it is optional. Without it (or with
a stale build, which is not used and warned about) :mod:`~comanip_ros.feasible.zonotope` runs its
numpy code, which gives the same results to round-off at about 2.3 times the cost.
"""

from __future__ import annotations

from types import ModuleType
from typing import Optional

from ..core.kernel import load, usable_build

#: The compiled kernel's interface version this module is written for (``VERSION`` in the C file).
KERNEL_VERSION = 1

#: The kernel's module, and what its warnings call it.
_MODULE, _WHAT = "comanip_ros.feasible._zonotope_kernel", "the zonotope kernel"


def usable(kernel: Optional[ModuleType]) -> Optional[ModuleType]:
    """``kernel`` if it is a build of the interface this module is written for, else None with a warning
    (a stale build left in place by an older install: its functions take other arguments)."""
    return usable_build(kernel, KERNEL_VERSION, _WHAT)


_kernel = load(_MODULE, KERNEL_VERSION, _WHAT)

#: The kernel module, or None: the numpy code alone.
kernel = _kernel


__all__ = ["KERNEL_VERSION", "kernel", "usable"]
