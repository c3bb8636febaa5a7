"""Weighting matrices ``W`` of the torque norm ``tau^T W tau <= 1`` (section III of the paper).

Diagonal weightings are represented by ``W^-1`` on the actuated DoF (size k):

- ``torque_limits`` (eq. 17): ``W^-1 = diag(k tau_i_max^2)``. Every torque of the box
  ``|tau_i| <= tau_i_max`` satisfies ``sum tau_i^2 / tau_i_max^2 <= k`` (eq. 18), so the ellipsoid
  contains every CoM acceleration the box can produce.
- ``torque_limits_unscaled`` (Gu et al. 2015): ``W^-1 = diag(tau_i_max^2)``; for comparison only,
  it does not contain the feasible set in general.
- ``identity``: ``W = I``, all actuators alike.
- ``diagonal``: a user ``W = diag(w)``, ``w > 0`` (k values, or a mapping joint -> weight).

``joint_accelerations`` (eqs. 19-21) is ``W = Jq^T Wq Jq`` with ``Wq`` symmetric positive definite
(nv x nv): scalar, diagonal (nv) or full. It depends on the configuration and is singular when some
torques produce no joint acceleration, so the analyzer evaluates it with the pseudo-inverse form of
the specification instead of a ``W^-1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Union

import numpy as np

from ..exceptions import WeightingError
from .model import real_array

WEIGHTINGS = ("torque_limits", "torque_limits_unscaled", "identity", "diagonal", "joint_accelerations")


@dataclass(frozen=True)
class Weighting:
    """A weighting by name with its parameters.

    :param name: one of :data:`WEIGHTINGS`.
    :param weights: for ``diagonal``: the diagonal of ``W`` (k values or ``{joint: weight}``).
    :param joint_weights: for ``joint_accelerations``: ``Wq`` as a scalar, nv values or an nv x nv matrix.
    """

    name: str = "torque_limits"
    weights: Union[None, Mapping[str, float], np.ndarray, list] = field(default=None, compare=False)
    joint_weights: Union[None, float, np.ndarray, list] = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or self.name not in WEIGHTINGS:
            raise WeightingError(f"unknown weighting '{self.name}'; choose one of {', '.join(WEIGHTINGS)}")
        if self.name == "diagonal" and self.weights is None:
            raise WeightingError("weighting 'diagonal' needs weights (the diagonal of W, one per actuated joint)")

    @property
    def is_diagonal(self) -> bool:
        return self.name != "joint_accelerations"

    def inverse_diagonal(self, robot) -> np.ndarray:
        """``diag(W^-1)`` over the actuated DoF (size k) for the diagonal weightings."""
        k = robot.num_actuated
        if self.name == "identity":
            return np.ones(k)
        if self.name in ("torque_limits", "torque_limits_unscaled"):
            limits = robot.torque_limits()
            scale = float(k) if self.name == "torque_limits" else 1.0
            return scale * limits**2
        if self.name == "diagonal":
            w = _per_actuated(self.weights, robot)
            if not (np.all(np.isfinite(w)) and np.all(w > 0)):
                raise WeightingError("diagonal weights must be positive and finite")
            return 1.0 / w
        raise WeightingError(f"weighting '{self.name}' has no constant diagonal W^-1")

    def joint_weight_matrix(self, robot) -> np.ndarray:
        """``Wq`` (nv x nv, symmetric positive definite) for ``joint_accelerations``."""
        nv = robot.nv
        wq = 1.0 if self.joint_weights is None else self.joint_weights
        arr = real_array(wq, "joint_weights (Wq)", WeightingError)
        if arr.ndim == 0:
            mat = float(arr) * np.eye(nv)
        elif arr.shape == (nv,):
            mat = np.diag(arr)
        elif arr.shape == (nv, nv):
            mat = arr
        else:
            raise WeightingError(f"joint_weights must be a scalar, {nv} values or a {nv}x{nv} matrix; "
                                 f"got shape {arr.shape}")
        if not np.all(np.isfinite(mat)) or not np.allclose(mat, mat.T, rtol=1e-12, atol=1e-12):
            raise WeightingError("joint_weights (Wq) must be finite and symmetric")
        try:
            np.linalg.cholesky(mat)
        except np.linalg.LinAlgError:
            raise WeightingError("joint_weights (Wq) must be positive definite") from None
        return 0.5 * (mat + mat.T)


def _per_actuated(values, robot) -> np.ndarray:
    if isinstance(values, Mapping):
        missing = [n for n in robot.actuated_names if n not in values]
        unknown = [n for n in values if n not in robot.actuated_names]
        if unknown:
            raise WeightingError(f"weights given for unknown or passive joints: {', '.join(map(str, unknown))}")
        if missing:
            raise WeightingError(f"weights missing for joints: {', '.join(missing)}")
        return real_array([values[n] for n in robot.actuated_names], "weights", WeightingError)
    arr = real_array(values, "weights", WeightingError)
    if arr.ndim == 0:
        return np.full(robot.num_actuated, float(arr))
    if arr.shape != (robot.num_actuated,):
        raise WeightingError(f"weights must have {robot.num_actuated} values (one per actuated DoF), got {arr.shape}")
    return arr


def as_weighting(spec) -> Weighting:
    """A :class:`Weighting` from itself or a name."""
    if isinstance(spec, Weighting):
        return spec
    if isinstance(spec, str):
        return Weighting(spec)
    raise WeightingError(f"weighting must be a name or a Weighting, got {spec!r}")


