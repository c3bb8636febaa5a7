"""Independent truth for the tests: constrained dynamics rebuilt from Pinocchio primitives.

Nothing here uses comanip_ros's formulas: Jc comes from computeFrameJacobian, the drift from
frame accelerations, the acceleration from a dense KKT solve.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from comanip_ros import RobotModel

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def constraint_jacobian(robot: RobotModel, contacts, q) -> np.ndarray:
    """``Jc`` rebuilt from scratch with computeFrameJacobian (points: linear rows, world-aligned;
    surfaces: the 6 rows of the frame's twist in the frame)."""
    model = robot.model
    data = model.createData()
    rows = []
    for c in contacts:
        fid = model.getFrameId(c.frame)
        if c.kind == "point":
            rows.append(pin.computeFrameJacobian(model, data, q, fid, LWA)[:3])
        else:
            rows.append(pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL))
    return np.vstack(rows) if rows else np.zeros((0, model.nv))


def consistent_velocity(robot: RobotModel, contacts, q, rng, scale: float = 1.0) -> np.ndarray:
    """A random velocity in the null space of ``Jc`` (it satisfies the contacts exactly)."""
    v = scale * rng.normal(size=robot.nv)
    Jc = constraint_jacobian(robot, contacts, q)
    if not len(Jc):
        return v
    _, s, Vt = np.linalg.svd(Jc)
    rank = int(np.sum(s > 1e-10 * s[0]))
    N = Vt[rank:].T
    return N @ (N.T @ v)


def kkt_com_acceleration(robot: RobotModel, contacts, q, v, tau) -> np.ndarray:
    """Truth for ``cddot``: solve ``[M -Jc^T; Jc 0][a; f] = [B tau - h - g; -Jcdot v]`` from
    crba, rnea and frame accelerations, then ``centerOfMass(q, v, a)``. Least squares handles
    redundant rows (the acceleration is still unique)."""
    model = robot.model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.rnea(model, data, q, v, np.zeros(model.nv))
    Btau = np.zeros(model.nv)
    Btau[robot.actuated_dofs] = tau
    Jc = constraint_jacobian(robot, contacts, q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    drift = []
    for c in contacts:
        fid = model.getFrameId(c.frame)
        if c.kind == "point":
            drift.append(pin.getFrameClassicalAcceleration(model, data, fid, LWA).linear)
        else:
            drift.append(pin.getFrameAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL).vector)
    if drift:
        gamma = np.concatenate(drift)
        l = len(gamma)
        kkt = np.block([[M, -Jc.T], [Jc, np.zeros((l, l))]])
        sol = np.linalg.lstsq(kkt, np.concatenate([Btau - h, -gamma]), rcond=1e-13)[0]
        a = sol[: model.nv]
    else:
        a = np.linalg.solve(M, Btau - h)
    pin.centerOfMass(model, data, q, v, a)
    return data.acom[0].copy()


def constraint_dynamics_com_acceleration(robot: RobotModel, contacts, q, v, tau) -> np.ndarray:
    """Truth from Pinocchio's own ``constraintDynamics`` (rigid 3D/6D constraint models), then
    ``centerOfMass(q, v, a)``. Pinocchio 3 and 4 differ in how ``initConstraintDynamics`` is called."""
    model = robot.model
    data = model.createData()
    models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for c in contacts:
        frame = model.frames[model.getFrameId(c.frame)]
        joint = frame.parentJoint
        if c.kind == "point":
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, joint, frame.placement, LWA)
        else:
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, joint, frame.placement,
                                          pin.ReferenceFrame.LOCAL)
        models.append(cm)
        datas.append(cm.createData())
    try:
        pin.initConstraintDynamics(model, data, models, datas)
    except Exception:  # Pinocchio 3: (model, data, models)
        pin.initConstraintDynamics(model, data, models)
    tau_full = np.zeros(model.nv)
    tau_full[robot.actuated_dofs] = tau
    a = pin.constraintDynamics(model, data, q, v, tau_full, models, datas, pin.ProximalSettings(1e-14, 0.0, 1))
    pin.centerOfMass(model, data, q, v, a)
    return data.acom[0].copy()


def constrained_jtau(robot: RobotModel, contacts, q) -> np.ndarray:
    """Truth for ``Jtau`` (3 x k, world frame): the CoM acceleration per unit actuated torque from the
    dense KKT system of :func:`kkt_com_acceleration` (one right-hand side per actuated DoF, zero velocity
    and gravity terms, which only move the centre), then the CoM Jacobian of ``centerOfMass``'s
    ``J a``. None of comanip_ros's formulas (the analyzer's ``K``, ``S_cc``, centroidal form)."""
    model = robot.model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    B = np.zeros((model.nv, robot.num_actuated))
    B[robot.actuated_dofs, np.arange(robot.num_actuated)] = 1.0
    Jc = constraint_jacobian(robot, contacts, q)
    l = len(Jc)
    if l:
        kkt = np.block([[M, -Jc.T], [Jc, np.zeros((l, l))]])
        a = np.linalg.lstsq(kkt, np.vstack((B, np.zeros((l, B.shape[1])))), rcond=1e-13)[0][: model.nv]
    else:
        a = np.linalg.solve(M, B)
    J = pin.jacobianCenterOfMass(model, data, q)
    return J @ a


def torque_limit_matrix(robot: RobotModel, contacts, q, tau_max=None) -> np.ndarray:
    """Truth for the torque-limit ellipsoid's ``A = Jtau diag(k tau_max^2) Jtau^T`` (17), from
    :func:`constrained_jtau` and the model's effort limits (or ``tau_max``)."""
    Jtau = constrained_jtau(robot, contacts, q)
    limits = robot.effort_limits if tau_max is None else np.asarray(tau_max, float)
    return (Jtau * (robot.num_actuated * limits**2)) @ Jtau.T
