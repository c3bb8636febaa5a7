"""The friction feasible set (``feasible/friction.py``, ``feasible/wrench_cone.py``) against truth from outside.

- the contact wrench cone of a rectangular sole against a small LP over four corner forces, each in its
  friction pyramid; the point pyramid against the Coulomb cone it is inscribed in;
- the contact wrench map ``lambda(tau)`` against a dense KKT solve of the constrained dynamics and against
  Pinocchio's ``constraintDynamics``;
- support values against a dense generic LP (scipy ``linprog``) over ``(a, tau, lambda)`` with the dynamics
  as equality constraints, built here from ``crba``, ``rnea`` and frame Jacobians;
- every vertex's torque against the box and, through the KKT wrenches it produces, every contact row;
- with no contact rows, the torque zonotope (``feasible/zonotope.py``); inside it otherwise;
- velocity: the set changes shape, the ellipsoid does not;
- empty sets on a robot too weak to keep its contacts, and redundant contacts, the paper's planar chains.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from comanip_ros import Contact, ManipulabilityAnalyzer, RobotModel
from comanip_ros.feasible.friction import FrictionSet, FrictionSetSolver, friction_set
from comanip_ros.core.robots import PRESETS
from comanip_ros.feasible.wrench_cone import (
    ContactFriction,
    contact_cone,
    normal_basis,
    point_cone,
    pyramid_rows,
    surface_cone,
    surface_wrench_cone,
)
from comanip_ros.feasible.zonotope import torque_zonotope
from comanip_ros.exceptions import ComanipError, ContactError
from oracle import constraint_jacobian, consistent_velocity
from planar import planar_chain_urdf

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
TALOS = PRESETS["talos"].contacts
GO2 = PRESETS["go2"].contacts
LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


# ---------------------------------------------------------------------------------------------- truth


class Dynamics:
    """The constrained dynamics at ``(q, v)`` rebuilt from Pinocchio primitives (none of friction.py's
    formulas): ``M`` (crba), ``h`` (rnea at zero acceleration), ``Jc`` (computeFrameJacobian: points
    world-aligned, surfaces LOCAL), the contact drift ``gamma``, the CoM Jacobian ``J`` and drift.
    ``T`` (l x l) takes its wrenches to the friction set's, world-aligned (a surface's force and moment
    about its frame origin in world axes: ``diag(R, R)``, R from framesForwardKinematics): :meth:`kkt`
    returns those, and :meth:`support` takes rows ``C`` on them."""

    def __init__(self, robot: RobotModel, contacts, q, v):
        model = robot.model
        data = model.createData()
        self.robot, self.contacts = robot, tuple(contacts)
        M = pin.crba(model, data, q)
        self.M = np.triu(M) + np.triu(M, 1).T
        self.h = pin.rnea(model, data, q, v, np.zeros(model.nv))
        self.B = np.eye(model.nv)[:, robot.actuated_dofs]
        self.Jc = constraint_jacobian(robot, contacts, q)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        drift = []
        for c in contacts:
            fid = model.getFrameId(c.frame)
            if c.kind == "point":
                drift.append(pin.getFrameClassicalAcceleration(model, data, fid, LWA).linear)
            else:
                drift.append(pin.getFrameAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL).vector)
        self.gamma = np.concatenate(drift) if drift else np.zeros(0)
        placements = model.createData()
        pin.framesForwardKinematics(model, placements, q)
        blocks = []
        for c in contacts:
            R = placements.oMf[model.getFrameId(c.frame)].rotation.copy()
            blocks.append(np.eye(3) if c.kind == "point" else np.kron(np.eye(2), R))
        self.T = _block_diagonal(blocks)
        self.J = pin.jacobianCenterOfMass(model, model.createData(), q).copy()
        pin.centerOfMass(model, data, q, v, np.zeros(model.nv))
        self.Jdot_v = data.acom[0].copy()

    def kkt(self, tau):
        """``(a, lambda, cddot)`` from ``[M -Jc^T; Jc 0][a; lambda] = [B tau - h; -gamma]`` (least squares:
        the minimum-norm wrenches when the contacts are redundant)."""
        nv, l = self.M.shape[0], len(self.gamma)
        K = np.block([[self.M, -self.Jc.T], [self.Jc, np.zeros((l, l))]])
        sol = np.linalg.lstsq(K, np.concatenate((self.B @ tau - self.h, -self.gamma)), rcond=1e-13)[0]
        a = sol[:nv]
        return a, self.T @ sol[nv:], self.J @ a + self.Jdot_v

    def support(self, direction, C, d, tau_max, level: bool = False) -> float:
        """``max direction . cddot`` by a dense LP over ``z = (a, tau, lambda)``: ``M a + h = B tau + Jc^T lambda``,
        ``Jc a = -gamma``, ``C lambda <= d``, ``|tau| <= tau_max`` (and ``cddot_z = 0`` for the level cut);
        ``-inf`` when infeasible."""
        nv, k, l = self.M.shape[0], self.B.shape[1], len(self.gamma)
        C = np.asarray(C, dtype=float) @ self.T if len(C) else C  # rows on the LOCAL wrenches
        A_eq = np.block([[self.M, -self.B, -self.Jc.T], [self.Jc, np.zeros((l, k)), np.zeros((l, l))]])
        b_eq = np.concatenate((-self.h, -self.gamma))
        if level:
            A_eq = np.vstack((A_eq, np.concatenate((self.J[2], np.zeros(k + l)))))
            b_eq = np.append(b_eq, -self.Jdot_v[2])
        A_ub = np.hstack((np.zeros((len(C), nv + k)), C)) if len(C) else None
        bounds = [(None, None)] * nv + [(-t, t) for t in tau_max] + [(None, None)] * l
        cost = -np.concatenate((np.asarray(direction, float) @ self.J, np.zeros(k + l)))
        res = linprog(cost, A_ub=A_ub, b_ub=d if len(C) else None, A_eq=A_eq, b_eq=b_eq, bounds=bounds,
                      method="highs", options=LP_OPTIONS)
        if res.status == 2:
            return -math.inf
        assert res.status == 0, res.message
        return float(-res.fun + np.asarray(direction, float) @ self.Jdot_v)


def _block_diagonal(blocks) -> np.ndarray:
    n = sum(len(b) for b in blocks)
    out, row = np.zeros((n, n)), 0
    for b in blocks:
        out[row:row + len(b), row:row + len(b)] = b
        row += len(b)
    return out


def standing(name: str, robots, rng, scale: float = 0.0):
    """A robot preset's standing configuration, its contacts, and a velocity that keeps them."""
    preset = PRESETS[name]
    robot = robots[name]
    q = preset.standing_configuration(robot)
    v = consistent_velocity(robot, preset.contacts, q, rng, scale) if scale else np.zeros(robot.nv)
    return robot, preset.contacts, q, v


def directions(rng, n: int) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------------- the cones


def corner_feasible(wrench, X, Y, offset, mu_corner, f_min) -> bool:
    """Whether the wrench at the frame origin (frame axes) is the resultant of four forces at the sole's
    corners, each with ``|f_x|, |f_y| <= mu_corner f_z``, their normal forces summing to at least ``f_min``."""
    corners = [np.array(offset) + np.array([sx * X, sy * Y, 0.0]) for sx in (1, -1) for sy in (1, -1)]
    A = np.zeros((6, 12))
    G = []
    for i, p in enumerate(corners):
        A[:3, 3 * i:3 * i + 3] = np.eye(3)
        A[3:, 3 * i:3 * i + 3] = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])  # p x
        for row in ([1, 0, -mu_corner], [-1, 0, -mu_corner], [0, 1, -mu_corner], [0, -1, -mu_corner]):
            g = np.zeros(12)
            g[3 * i:3 * i + 3] = row
            G.append(g)
    h = np.zeros(len(G))
    if f_min is not None:
        G.append(np.tile([0.0, 0.0, -1.0], 4))
        h = np.append(h, -f_min)
    res = linprog(np.zeros(12), A_ub=np.array(G), b_ub=h, A_eq=A, b_eq=wrench, bounds=(None, None), method="highs")
    assert res.status in (0, 2)
    return res.status == 0


@pytest.mark.parametrize("friction", [
    ContactFriction(),
    ContactFriction(mu=0.4, f_min=5.0, half_length=0.12, half_width=0.06, sole_offset=(0.03, -0.01, -0.02)),
    ContactFriction(mu=1.3, half_length=0.05, half_width=0.15),
])
def test_surface_cone_is_four_corner_forces(friction, rng):
    C, d = surface_cone(friction)
    assert C.shape == (17, 6)
    X, Y = friction.half_length, friction.half_width
    inside = outside = 0
    for _ in range(400):
        fz = 60.0 + 30.0 * rng.normal()  # some pull (fz < 0)
        f = np.array([0.4 * friction.mu * rng.normal() * fz, 0.4 * friction.mu * rng.normal() * fz, fz])
        tau = rng.normal(size=3) * [0.7 * Y, 0.7 * X, 0.25 * (X + Y)] * abs(fz)  # about the sole centre
        wrench = np.concatenate((f, tau + np.cross(friction.sole_offset, f)))  # about the frame origin
        closed_form = bool(np.all(C @ wrench <= d + 1e-9 * np.abs(wrench).max()))
        truth = corner_feasible(wrench, X, Y, friction.sole_offset, friction.mu / math.sqrt(2.0), friction.f_min)
        assert closed_form == truth, (wrench, C @ wrench - d)
        inside += truth
        outside += not truth
    assert inside > 40 and outside > 40  # both answers were tested


def test_caron_rows_alone(rng):
    """The 16 closed-form rows with an arbitrary corner coefficient, at the sole centre."""
    W = surface_wrench_cone(0.1, 0.05, 0.6)
    assert W.shape == (16, 6)
    answers = []
    for _ in range(200):
        w = rng.normal(size=6) * [0.3, 0.3, 0.3, 0.04, 0.07, 0.03] + [0, 0, 1.0, 0, 0, 0]
        answers.append(corner_feasible(w, 0.1, 0.05, (0, 0, 0), 0.6, None))
        assert bool(np.all(W @ w <= 1e-12)) == answers[-1]
    assert 20 < sum(answers) < 180


@pytest.mark.parametrize("faces", [3, 4, 6, 16])
def test_point_pyramid_is_inscribed_in_the_coulomb_cone(faces, rng):
    mu = 0.6
    R = pin.utils.rpyToMatrix(0.3, -0.2, 1.1)
    for friction, n in ((ContactFriction(mu=mu, faces=faces, f_min=2.0), np.array([0.0, 0.0, 1.0])),
                        (ContactFriction(mu=mu, faces=faces, f_min=2.0, normal_frame="contact", normal_axis="-y"),
                         -R[:, 1])):
        C, d = point_cone(friction, R)
        assert C.shape == (faces + 1, 3)
        basis = normal_basis(friction, R)
        np.testing.assert_allclose(basis[:, 2], n, atol=1e-15)
        np.testing.assert_allclose(basis.T @ basis, np.eye(3), atol=1e-15)
        assert np.linalg.det(basis) > 0
        for _ in range(300):
            f = rng.normal(size=3) * 10.0 + 6.0 * n
            fn = float(f @ n)
            ft = math.sqrt(max(float(f @ f) - fn * fn, 0.0))
            ok = bool(np.all(C @ f <= d + 1e-12))
            if ok:  # inside the Coulomb cone, pushing at least f_min
                assert ft <= mu * fn + 1e-9 and fn >= 2.0 - 1e-12
            if fn >= 2.0 and ft <= mu * math.cos(math.pi / faces) * fn - 1e-9:  # inside the inscribed cone
                assert ok
    if faces == 4:  # the inner linearised pyramid of the specification
        np.testing.assert_allclose(pyramid_rows(mu, 4)[:, 2], -mu / math.sqrt(2.0))


def test_contact_friction_is_checked():
    for bad in (dict(mu=0.0), dict(mu=-1.0), dict(mu=math.inf), dict(f_min=-1.0), dict(faces=2), dict(faces=4.0),
                dict(half_length=0.0), dict(half_width=math.nan), dict(normal_axis="w"), dict(normal_frame="base"),
                dict(sole_offset=(0.0, 0.0)), dict(mu="0.7"), dict(f_min=True)):
        with pytest.raises(ComanipError):
            ContactFriction(**bad)
    assert ContactFriction(sole_offset=np.array([0.01, 0, 0])).sole_offset == (0.01, 0.0, 0.0)
    with pytest.raises(ComanipError):
        point_cone(ContactFriction(normal_frame="contact"))  # needs the frame's rotation
    with pytest.raises(ComanipError):
        contact_cone("line", ContactFriction())


def test_pyramid_faces_are_bounded_as_the_node_bounds_them():
    """``ContactFriction.faces`` took any integer (10**9 faces: rows that fill the memory); it takes the
    node's ``pyramid_faces`` range, 3 to 64, and refuses the rest with a ContactError naming the range."""
    from comanip_ros.feasible.wrench_cone import MAX_FACES, MIN_FACES
    from comanip_ros.pipeline.config import CONTACT_PARAMS

    assert (MIN_FACES, MAX_FACES) == (3, 64)
    assert next(p.range for p in CONTACT_PARAMS if p.name == "pyramid_faces") == (MIN_FACES, MAX_FACES)
    assert ContactFriction(faces=64).faces == 64 and ContactFriction(faces=np.int64(3)).faces == 3
    for bad in (65, 10 ** 9, 10 ** 5000, np.int64(1000), 2, -4):
        with pytest.raises(ContactError, match="faces must be a whole number from 3 to 64"):
            ContactFriction(faces=bad)


def test_frictions_argument(robots):
    robot = robots["talos"]
    left, right = (c.frame for c in TALOS)
    solver = FrictionSetSolver(robot, TALOS, {left: ContactFriction(mu=0.3)})
    assert solver.frictions == (ContactFriction(mu=0.3), ContactFriction())
    assert FrictionSetSolver(robot, TALOS, ContactFriction(mu=0.2)).frictions == (ContactFriction(mu=0.2),) * 2
    with pytest.raises(ComanipError):
        FrictionSetSolver(robot, TALOS, {"not_a_contact": ContactFriction()})
    with pytest.raises(ComanipError):
        FrictionSetSolver(robot, TALOS, [ContactFriction()])
    with pytest.raises(ComanipError):
        FrictionSetSolver(robot, TALOS, [ContactFriction(), 0.7])
    with pytest.raises(ComanipError):
        FrictionSetSolver(robot, TALOS, tau_max=np.ones(3))


# ---------------------------------------------------------------------------------------------- the wrench map


@pytest.mark.parametrize("name", ["talos", "go2", "g1"])
def test_wrench_map_is_the_constrained_dynamics(name, robots, rng):
    robot = robots[name]
    contacts = PRESETS[name].contacts
    solver = FrictionSetSolver(robot, contacts)
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    base = PRESETS[name].standing_configuration(robot)
    for trial in range(3):
        q = base.copy()
        q[7:] += 0.1 * rng.normal(size=robot.nq - 7)
        v = consistent_velocity(robot, contacts, q, rng)
        F = solver.compute(q, v)
        e = analyzer.compute(q, v)
        scale = float(np.abs(e.Jtau).max())
        np.testing.assert_allclose(F.Jtau, e.Jtau, rtol=1e-8, atol=1e-8 * scale)
        np.testing.assert_allclose(F.center, e.center, rtol=1e-8, atol=1e-8 * np.abs(e.center).max())
        truth = Dynamics(robot, contacts, q, v)
        model = robot.model
        data = model.createData()
        models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
        for c in contacts:
            frame = model.frames[model.getFrameId(c.frame)]
            kind = pin.ContactType.CONTACT_3D if c.kind == "point" else pin.ContactType.CONTACT_6D
            reference = LWA if c.kind == "point" else pin.ReferenceFrame.LOCAL
            cm = pin.RigidConstraintModel(kind, model, frame.parentJoint, frame.placement, reference)
            models.append(cm)
            datas.append(cm.createData())
        try:
            pin.initConstraintDynamics(model, data, models, datas)
        except Exception:  # Pinocchio 3: (model, data, models)
            pin.initConstraintDynamics(model, data, models)
        for _ in range(3):
            tau = rng.uniform(-1, 1, robot.num_actuated) * F.tau_max
            _, lam, cddot = truth.kkt(tau)
            size = float(np.abs(lam).max())
            np.testing.assert_allclose(F.wrenches(tau), lam, rtol=1e-7, atol=1e-8 * size)
            np.testing.assert_allclose(F.Jtau @ tau + F.center, cddot, rtol=1e-7, atol=1e-8 * np.abs(cddot).max())
            tau_full = np.zeros(model.nv)
            tau_full[robot.actuated_dofs] = tau
            pin.constraintDynamics(model, data, q, v, tau_full, models, datas, pin.ProximalSettings(1e-14, 0.0, 1))
            np.testing.assert_allclose(F.wrenches(tau), truth.T @ data.lambda_c, rtol=1e-7, atol=1e-8 * size)


def test_velocity_is_projected_onto_the_contacts(robots, rng):
    """A velocity that violates the contacts gives the set of its projection, as the analyzer does."""
    robot, contacts, q, _ = standing("talos", robots, rng)
    v = rng.normal(size=robot.nv)
    solver = FrictionSetSolver(robot, contacts)
    F = solver.compute(q, v)
    np.testing.assert_allclose(F.center, ManipulabilityAnalyzer(robot, contacts).compute(q, v).center, rtol=1e-8,
                               atol=1e-10)


# ---------------------------------------------------------------------------------------------- support, vertices


def assert_vertex_torques_feasible(F, truth: Dynamics, polygon_or_polytope, tol_rows: float) -> None:
    """Every vertex's torque is in the box, and the KKT wrenches it produces keep every contact row; the
    KKT CoM acceleration is the vertex's."""
    vertices = polygon_or_polytope.vertices
    assert len(vertices) == len(polygon_or_polytope.torques) == len(polygon_or_polytope.wrenches)
    force_scale = max(float(np.abs(polygon_or_polytope.wrenches).max()), float(np.abs(F.lambda_0).max()))
    for i, tau in enumerate(polygon_or_polytope.torques):
        assert np.all(np.abs(tau) <= F.tau_max * (1 + 1e-9) + 1e-12)
        _, lam, cddot = truth.kkt(tau)
        if not F.redundant:
            np.testing.assert_allclose(polygon_or_polytope.wrenches[i], lam, rtol=1e-7, atol=1e-8 * force_scale)
        assert np.all(F.C @ polygon_or_polytope.wrenches[i] <= F.d + tol_rows)
        if not F.redundant:
            assert np.all(F.C @ lam <= F.d + tol_rows)
        scale = max(float(np.abs(cddot).max()), 1.0)
        np.testing.assert_allclose(polygon_or_polytope.accelerations[i] if hasattr(polygon_or_polytope, "accelerations")
                                   else vertices[i], cddot, atol=1e-7 * scale)
        if vertices.shape[1] == 2:
            np.testing.assert_allclose(vertices[i], cddot[:2], atol=1e-7 * scale)


@pytest.mark.parametrize("name", ["talos", "go2"])
def test_vertices_keep_every_contact(name, robots, rng):
    robot, contacts, q, v = standing(name, robots, rng, scale=0.5)
    F = friction_set(robot, q, v, contacts)
    truth = Dynamics(robot, contacts, q, v)
    tol_rows = 1e-6 * max(float(np.abs(F.lambda_0).max()), 1.0)
    assert not F.empty and len(F.horizontal.vertices) >= 6
    assert_vertex_torques_feasible(F, truth, F.horizontal, tol_rows)
    cut = F.level_cut
    assert not cut.is_empty
    assert_vertex_torques_feasible(F, truth, cut, tol_rows)
    assert np.abs(cut.accelerations[:, 2]).max() <= 1e-7 * np.abs(cut.accelerations).max()
    P = F.polytope()
    assert P.rank == 3 and P.converged
    assert_vertex_torques_feasible(F, truth, P, tol_rows)


@pytest.mark.parametrize("name", ["talos", "go2"])
def test_support_equals_a_dense_lp(name, robots, rng):
    robot, contacts, q, v = standing(name, robots, rng, scale=0.5)
    F = friction_set(robot, q, v, contacts)
    truth = Dynamics(robot, contacts, q, v)
    for d in directions(rng, 6):
        h = F.support(d)
        np.testing.assert_allclose(h, truth.support(d, F.C, F.d, F.tau_max), rtol=1e-6, atol=1e-6)
    # The exact projection: its support in the plane is the dense LP's in every direction.
    exact = friction_set(robot, q, v, contacts, tolerance=0.0).horizontal
    assert exact.exact and exact.area == pytest.approx(exact.outer_area, rel=1e-9)
    for angle in rng.uniform(0, 2 * math.pi, 6):
        u = np.array([math.cos(angle), math.sin(angle)])
        dense = truth.support(np.append(u, 0.0), F.C, F.d, F.tau_max)
        assert float((exact.vertices @ u).max()) == pytest.approx(dense, rel=1e-6, abs=1e-6)
    # The level cut likewise.
    cut = friction_set(robot, q, v, contacts, tolerance=0.0).level_cut
    for angle in rng.uniform(0, 2 * math.pi, 4):
        u = np.array([math.cos(angle), math.sin(angle)])
        dense = truth.support(np.append(u, 0.0), F.C, F.d, F.tau_max, level=True)
        assert float((cut.vertices @ u).max()) == pytest.approx(dense, rel=1e-6, abs=1e-6)
    # The default tolerance: the true area lies between the inner and outer polygons.
    shadow = F.horizontal
    assert shadow.converged and shadow.area <= exact.area * (1 + 1e-9) and exact.area <= shadow.outer_area * (1 + 1e-9)
    assert shadow.outer_area - shadow.area <= 1e-3 * shadow.outer_area


def test_polytope_to_its_tolerance(robots, rng):
    robot, contacts, q, v = standing("go2", robots, rng, scale=0.5)
    F = friction_set(robot, q, v, contacts)
    P = F.polytope()
    truth = Dynamics(robot, contacts, q, v)
    assert P.tolerance > 0 and P.volume > 0
    # Facets within the tolerance of the dense LP's support, vertices inside the set.
    for n, b in zip(P.normals[:: max(1, len(P.normals) // 8)], P.offsets[:: max(1, len(P.normals) // 8)]):
        h = truth.support(n, F.C, F.d, F.tau_max)
        assert b - 1e-6 <= h <= b + P.tolerance + 1e-6
    np.testing.assert_allclose(P.volume, ConvexHull(P.vertices).volume, rtol=1e-9)
    # Triangles counter-clockwise seen from outside.
    V, T = P.vertices, P.triangles
    centre = V.mean(axis=0)
    normal = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    assert np.all((normal * (V[T[:, 0]] - centre)).sum(axis=1) > 0)
    # A tighter tolerance: more volume, still inside.
    finer = F.polytope(P.tolerance / 4)
    assert finer.volume >= P.volume * (1 - 1e-9) and finer.tolerance == P.tolerance / 4
    assert F.polytope(P.tolerance / 4) is finer


@pytest.mark.parametrize("rows", [1, 63, 64, 65, 200])
def test_the_outer_bound_products_in_blocks(rows, rng):
    """The hull's outer bound ``max_j n_i . v_j``, computed in blocks of rows, is the plain product's."""
    from comanip_ros.feasible.refinement import _largest_products

    N, V = rng.normal(size=(rows, 3)), rng.normal(size=(150, 3))
    np.testing.assert_allclose(_largest_products(N, V), (N[:, None, :] * V[None]).sum(axis=2).max(axis=1),
                               rtol=1e-13, atol=1e-13)


# ---------------------------------------------------------------------------------------------- own contact model


def _skew(p) -> np.ndarray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def corner_force_support(truth: Dynamics, direction, tau_max, mu: float, half_length: float,
                         half_width: float) -> float:
    """``max direction . cddot`` from a contact model built here, not from ``F.C``, ``F.d`` or ``F.Lambda``
    (the specification's brute-force check): each sole pushes with four forces at its corners
    ``(+-X, +-Y, 0)`` of its frame, each in its pyramid ``|f_x|, |f_y| <= (mu / sqrt 2) f_z`` in the sole's
    axes, their resultant entering the dynamics through the sole's LOCAL Jacobian; a point contact with
    one force in ``|f_x|, |f_y| <= (mu / sqrt 2) f_z`` (world axes: a level floor). One dense LP over
    ``(a, tau, corner forces)`` with ``M a + h = B tau + sum J^T f``, ``Jc a = -gamma``, ``|tau| <= tau_max``."""
    nv, k = truth.M.shape[0], truth.B.shape[1]
    m = mu / math.sqrt(2.0)
    columns, row = [], 0
    for c in truth.contacts:
        if c.kind == "surface":
            J6 = truth.Jc[row:row + 6]
            row += 6
            for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                p = np.array([sx * half_length, sy * half_width, 0.0])
                columns.append(J6.T @ np.vstack((np.eye(3), _skew(p))))  # force at p: wrench (f, p x f)
        else:
            columns.append(truth.Jc[row:row + 3].T)
            row += 3
    Jf = np.hstack(columns)
    n = Jf.shape[1]
    pyramid = np.array([[1.0, 0.0, -m], [-1.0, 0.0, -m], [0.0, 1.0, -m], [0.0, -1.0, -m]])
    G = np.kron(np.eye(n // 3), pyramid)
    l = len(truth.gamma)
    A_eq = np.block([[truth.M, -truth.B, -Jf], [truth.Jc, np.zeros((l, k + n))]])
    b_eq = np.concatenate((-truth.h, -truth.gamma))
    A_ub = np.hstack((np.zeros((len(G), nv + k)), G))
    bounds = [(None, None)] * nv + [(-t, t) for t in tau_max] + [(None, None)] * n
    direction = np.asarray(direction, float)
    cost = -np.concatenate((direction @ truth.J, np.zeros(k + n)))
    res = linprog(cost, A_ub=A_ub, b_ub=np.zeros(len(G)), A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs",
                  options=LP_OPTIONS)
    assert res.status == 0, res.message
    return float(-res.fun + direction @ truth.Jdot_v)


@pytest.mark.parametrize("name", ["talos", "go2"])
def test_support_equals_corner_forces_in_their_pyramids(name, robots, rng):
    """End to end against the contact model above: the robot turned (yaw 0.7 rad) and tilted a little with
    its floor, so that the soles' axes are not the world's, moving; 3-D support values and the exact
    horizontal projection's."""
    preset, robot = PRESETS[name], robots[name]
    contacts = preset.contacts
    q = preset.standing_configuration(robot)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.08, -0.05, 0.7)).coeffs()
    v = consistent_velocity(robot, contacts, q, rng, 0.5)
    friction = ContactFriction()
    F = friction_set(robot, q, v, contacts, friction, tolerance=0.0)
    assert not F.empty
    truth = Dynamics(robot, contacts, q, v)

    def expected(d):
        return corner_force_support(truth, d, F.tau_max, friction.mu, friction.half_length, friction.half_width)

    for d in directions(rng, 5):
        assert F.support(d) == pytest.approx(expected(d), rel=1e-6, abs=1e-6)
    for angle in rng.uniform(0, 2 * math.pi, 4):
        u = np.array([math.cos(angle), math.sin(angle)])
        assert float((F.horizontal.vertices @ u).max()) == pytest.approx(expected(np.append(u, 0.0)), rel=1e-6,
                                                                          abs=1e-6)


# ---------------------------------------------------------------------------------------------- against Z


def rows_dropped(F: FrictionSet, tolerance: float = 0.0) -> FrictionSet:
    return FrictionSet(F.Jtau, F.center, F.tau_max, F.Lambda, F.lambda_0, np.zeros((0, len(F.lambda_0))), np.zeros(0),
                       tolerance=tolerance)


@pytest.mark.parametrize("name", ["talos", "go2"])
def test_without_contact_rows_it_is_the_zonotope(name, robots, rng):
    robot, contacts, q, v = standing(name, robots, rng, scale=0.5)
    F = rows_dropped(friction_set(robot, q, v, contacts))
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    Z = torque_zonotope(e.Jtau, robot.torque_limits(), e.center, e.matrix)
    shadow = F.horizontal
    assert shadow.exact
    assert shadow.area == pytest.approx(Z.horizontal.area, rel=1e-8)
    zv = Z.horizontal.vertices
    assert len(shadow.vertices) == len(zv)
    gap = np.sqrt(((shadow.vertices[:, None] - zv[None]) ** 2).sum(axis=2))
    assert gap.min(axis=1).max() <= 1e-7 * np.abs(zv).max()
    cut = F.level_cut
    assert cut.area == pytest.approx(Z.level_cut.area, rel=1e-7)
    assert cut.guaranteed_acceleration == pytest.approx(Z.level_cut.guaranteed_acceleration, rel=1e-7, abs=1e-9)
    assert shadow.guaranteed_acceleration == pytest.approx(Z.horizontal.guaranteed_acceleration, rel=1e-8, abs=1e-9)
    P = F.polytope()
    assert P.volume <= Z.volume * (1 + 1e-9)
    assert np.all(Z.contains(P.vertices, tol=1e-7 * np.abs(P.vertices).max()))
    for n, b in zip(P.normals, P.offsets):  # the set within the tolerance of every facet
        assert Z.support(n) <= b + P.tolerance * (1 + 1e-6)


@pytest.mark.parametrize("name", ["talos", "go2"])
def test_inside_the_zonotope(name, robots, rng):
    robot, contacts, q, v = standing(name, robots, rng, scale=0.5)
    F = friction_set(robot, q, v, contacts)
    Z = torque_zonotope(F.Jtau, F.tau_max, F.center)
    size = float(np.abs(F.horizontal.accelerations).max())
    assert np.all(Z.horizontal.contains(F.horizontal.vertices, tol=1e-7 * size))
    assert np.all(Z.contains(F.horizontal.accelerations, tol=1e-7 * size))
    assert np.all(Z.contains(F.polytope().vertices, tol=1e-7 * size))
    assert np.all(Z.contains(F.level_cut.accelerations, tol=1e-7 * size))
    assert F.horizontal.outer_area <= Z.horizontal.area * (1 + 1e-6)
    # Property 5 of the specification: the projection holds the cut.
    assert F.horizontal.area >= F.level_cut.area
    assert F.horizontal.guaranteed_acceleration >= F.level_cut.guaranteed_acceleration - 1e-9
    assert F.polytope().volume <= Z.volume


def test_infinite_friction_is_not_the_zonotope(robots, rng):
    """Cones stay unilateral: with mu 50 and 10 m soles the feet still cannot pull, so the set stays
    strictly inside the zonotope, and it is larger than with mu 0.7 and real soles."""
    robot, contacts, q, v = standing("talos", robots, rng)
    real = friction_set(robot, q, v, contacts, ContactFriction(mu=0.7, half_length=0.1, half_width=0.05))
    slippery_free = friction_set(robot, q, v, contacts, ContactFriction(mu=50.0, half_length=5.0, half_width=5.0))
    Z = torque_zonotope(real.Jtau, real.tau_max, real.center)
    assert real.horizontal.outer_area < slippery_free.horizontal.area
    assert slippery_free.horizontal.outer_area < 0.99 * Z.horizontal.area
    # What binds is not friction: the friction rows (0-3 of each sole) are slack at every vertex, while
    # centre-of-pressure rows (4-7: |tau_x| <= Y f_z, |tau_y| <= X f_z, which need f_z > 0) bind at some.
    W = slippery_free.horizontal.wrenches
    slack = slippery_free.d[None] - W @ slippery_free.C.T
    scale = float(np.abs(W).max())
    friction_rows = np.r_[0:4, 17:21]
    cop_rows = np.r_[4:8, 21:25]
    assert float(slack[:, friction_rows].min()) > 1e-3 * scale
    assert float(slack[:, cop_rows].min()) <= 1e-6 * scale


# ---------------------------------------------------------------------------------------------- velocity


def test_velocity_changes_the_shape_not_the_ellipsoid(robots, rng):
    """The paper's Fig. 3 claim: the ellipsoid (and the zonotope) only move with velocity, the friction set
    changes shape: its support difference is no linear function ``d . t``."""
    robot, contacts, q, _ = standing("talos", robots, rng)
    v = consistent_velocity(robot, contacts, q, rng, 3.0)
    solver = FrictionSetSolver(robot, contacts)
    still, moving = solver.compute(q), solver.compute(q, v)
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    e0, e1 = analyzer.compute(q), analyzer.compute(q, v)
    np.testing.assert_allclose(e1.matrix, e0.matrix, rtol=1e-9, atol=1e-9 * np.abs(e0.matrix).max())
    assert np.abs(e1.center - e0.center).max() > 0.1  # it moved
    np.testing.assert_allclose(moving.Lambda, still.Lambda, rtol=1e-9, atol=1e-9 * np.abs(still.Lambda).max())
    assert np.abs(moving.lambda_0 - still.lambda_0).max() > 1.0
    D = directions(rng, 24)
    diff = moving.support(D) - still.support(D)
    t, *_ = np.linalg.lstsq(D, diff, rcond=None)
    residual = float(np.abs(D @ t - diff).max())
    Z0 = torque_zonotope(still.Jtau, still.tau_max, still.center)
    Z1 = torque_zonotope(moving.Jtau, moving.tau_max, moving.center)
    zdiff = Z1.support(D) - Z0.support(D)
    np.testing.assert_allclose(zdiff, D @ (moving.center - still.center), atol=1e-9 * np.abs(zdiff).max())
    assert residual > 0.05 * float(np.abs(diff).max()) and residual > 0.1  # m/s^2: not a translation
    assert abs(moving.horizontal.area - still.horizontal.area) > 1e-3 * still.horizontal.area


# ---------------------------------------------------------------------------------------------- empty sets


def test_a_robot_too_weak_to_keep_its_contacts(robots, rng):
    """Talos with 1 % of its torques on a floor of mu 0.2: at zero torque the legs splay (the KKT wrenches
    push sideways), and no torque in the box can hold them within the friction cones."""
    robot, contacts, q, v = standing("talos", robots, rng)
    weak = 0.01 * robot.torque_limits()
    F = friction_set(robot, q, v, contacts, ContactFriction(mu=0.2), tau_max=weak)
    assert F.empty
    truth = Dynamics(robot, contacts, q, v)
    assert truth.support([0, 0, 1.0], F.C, F.d, weak) == -math.inf  # the dense LP agrees
    assert F.most_violated in {c.frame for c in contacts} and F.violation > 0
    assert len(F.contact_violations) == 2 and max(F.contact_violations) <= F.violation * (1 + 1e-9)
    assert F.horizontal.is_empty and F.horizontal.area == 0 and F.horizontal.guaranteed_acceleration == -math.inf
    assert F.level_cut.is_empty and F.polytope().is_empty and F.support([1.0, 0, 0]) == -math.inf
    # Full torques keep them (and the same solver's next set is not empty).
    G = friction_set(robot, q, v, contacts, ContactFriction(mu=0.2))
    assert not G.empty and G.most_violated is None and G.violation is None
    assert truth.support([0, 0, 1.0], G.C, G.d, G.tau_max) > -math.inf


def test_the_most_violated_contact_is_named(robots, rng):
    robot, contacts, q, v = standing("talos", robots, rng)
    left, right = (c.frame for c in contacts)
    weight = pin.computeTotalMass(robot.model) * 9.81
    frictions = {left: ContactFriction(f_min=5.0 * weight)}  # the left foot must push five times the weight
    solver = FrictionSetSolver(robot, contacts, frictions)
    F = solver.compute(q, v)
    assert F.empty and F.most_violated == left
    assert F.contact_violations[0] > 0.0 == F.contact_violations[1]  # the right foot alone can be kept
    assert F.violation >= F.contact_violations[0] * (1 - 1e-9)
    assert Dynamics(robot, contacts, q, v).support([0, 0, 1.0], F.C, F.d, F.tau_max) == -math.inf
    # An empty set from the horizontal projection first (no feasibility LP of its own) is empty too.
    G = solver.compute(q, v)
    assert G.horizontal.is_empty and G.empty


# ---------------------------------------------------------------------------------------------- redundant, planar


@pytest.fixture(scope="module")
def talos_with_sole_points():
    robot = PRESETS["talos"].load()
    model = robot.model
    sole = model.frames[model.getFrameId("left_sole_link")]
    for name, (x, y) in {"toe_left": (0.1, 0.05), "heel_right": (-0.1, -0.05)}.items():
        placement = sole.placement * pin.SE3(np.eye(3), np.array([x, y, 0.0]))
        model.addFrame(pin.Frame(f"left_{name}", sole.parentJoint, placement, pin.FrameType.OP_FRAME))
    return robot


def test_redundant_contacts(talos_with_sole_points, rng):
    """Both soles and two points of the left sole: the torques do not determine the wrenches; the set
    (wrenches as extra LP variables) equals the dense LP's, and its vertices' wrenches keep the dynamics."""
    robot = talos_with_sole_points
    contacts = TALOS + (Contact("left_toe_left", "point"), Contact("left_heel_right", "point"))
    q = PRESETS["talos"].standing_configuration(robot)
    v = consistent_velocity(robot, contacts, q, rng, 0.5)
    frictions = [ContactFriction(), ContactFriction(), ContactFriction(mu=0.5), ContactFriction(mu=0.5)]
    F = friction_set(robot, q, v, contacts, frictions)
    assert F.redundant and F.null.shape == (18, 6)
    truth = Dynamics(robot, contacts, q, v)
    Jc = truth.T @ truth.Jc  # the rows F's wrenches are on (world-aligned)
    assert np.abs(Jc.T @ F.null).max() <= 1e-9 * np.abs(Jc).max()
    for d in directions(rng, 4):
        np.testing.assert_allclose(F.support(d), truth.support(d, F.C, F.d, F.tau_max), rtol=1e-6, atol=1e-6)
    shadow = F.horizontal
    tol_rows = 1e-6 * float(np.abs(shadow.wrenches).max())
    for tau, lam, cddot in zip(shadow.torques, shadow.wrenches, shadow.accelerations):
        assert np.all(np.abs(tau) <= F.tau_max * (1 + 1e-9))
        assert np.all(F.C @ lam <= F.d + tol_rows)
        a, _, kkt_cddot = truth.kkt(tau)  # the acceleration is unique
        np.testing.assert_allclose(cddot, kkt_cddot, atol=1e-7 * np.abs(kkt_cddot).max())
        residual = truth.M @ a + truth.h - truth.B @ tau - Jc.T @ lam  # these wrenches realise it
        assert np.abs(residual).max() <= 1e-7 * np.abs(Jc.T @ lam).max()
    # Without the two points the set is no larger in any direction (more contacts, more ways to push).
    G = friction_set(robot, q, v, TALOS)
    assert G.horizontal.area <= shadow.outer_area * (1 + 1e-6)


def test_planar_chain_with_a_unilateral_tip(rng):
    """The paper's four-link chain (horizontal plane), its tip on a wall of normal world y with mu 0.5:
    every acceleration is in the plane, so the projection and the level cut are the same polygon and
    the polytope is flat; the tip's out-of-plane force is undetermined (redundant)."""
    robot = RobotModel.from_urdf(planar_chain_urdf(4), floating_base=False, passive_joints=("joint1",))
    contacts = (Contact("tip", "point"),)
    q = np.array([0.4, -0.9, 0.7, 0.5])
    v = consistent_velocity(robot, contacts, q, rng, 0.5)
    frictions = ContactFriction(mu=0.5, normal_axis="y", faces=8)
    F = friction_set(robot, q, v, contacts, frictions, tolerance=0.0)
    assert F.redundant and not F.empty
    truth = Dynamics(robot, contacts, q, v)
    for angle in rng.uniform(0, 2 * math.pi, 4):
        u = np.array([math.cos(angle), math.sin(angle), 0.0])
        dense = truth.support(u, F.C, F.d, F.tau_max)
        assert F.support(u) == pytest.approx(dense, rel=1e-6, abs=1e-9)
        assert float((F.horizontal.vertices @ u[:2]).max()) == pytest.approx(dense, rel=1e-6, abs=1e-9)
    assert F.level_cut.area == pytest.approx(F.horizontal.area, rel=1e-9)
    assert F.polytope().rank == 2 and F.polytope().volume == 0.0
    Z = torque_zonotope(F.Jtau[:2], F.tau_max, F.center[:2])
    assert 0 < F.horizontal.area < Z.area
    # The wall pushes: every vertex's tip force has f_y >= 0.
    assert float(F.horizontal.wrenches[:, 1].min()) >= -1e-9 * float(np.abs(F.horizontal.wrenches).max())


def test_without_highspy_scipy_gives_the_same_set(robots, rng, monkeypatch):
    """Where highspy is not installed the LPs go to scipy's linprog (HiGHS too): the same answers."""
    from comanip_ros.feasible import lp as lp_module

    robot, contacts, q, v = standing("go2", robots, rng, scale=0.5)
    fast = friction_set(robot, q, v, contacts, tolerance=0.0)
    monkeypatch.setattr(lp_module, "USE_HIGHSPY", False)
    slow = friction_set(robot, q, v, contacts, tolerance=0.0)
    assert slow.program._highspy is False
    assert slow.horizontal.area == pytest.approx(fast.horizontal.area, rel=1e-7)
    assert slow.level_cut.area == pytest.approx(fast.level_cut.area, rel=1e-7)
    d = directions(rng, 3)
    np.testing.assert_allclose(slow.support(d), fast.support(d), rtol=1e-7)
    weak = friction_set(robot, q, v, contacts, ContactFriction(mu=0.7, f_min=1e4))
    assert weak.empty and weak.most_violated in {c.frame for c in contacts} and weak.horizontal.is_empty


# ---------------------------------------------------------------------------- the result's e.friction
def test_an_evaluation_gives_its_friction_set_on_request(robots, rng):
    preset = PRESETS["talos"]
    robot = robots["talos"]
    q = preset.standing_configuration(robot)
    v = consistent_velocity(robot, preset.contacts, q, rng)
    frictions = {preset.contacts[0].frame: ContactFriction(mu=0.4)}
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts, frictions=frictions)
    buffer = v.copy()
    e = analyzer.compute(q, buffer)
    buffer[:] = 1e3  # the caller's buffer changes after the evaluation (the pipelines reuse theirs) ...
    direct = FrictionSetSolver(robot, preset.contacts, frictions).compute(q, v)
    assert e._friction is None  # not paid for until read
    assert e.friction.horizontal.area == pytest.approx(direct.horizontal.area, rel=1e-9)  # ... its own v counts
    assert e.friction is e.friction and e.in_frame(e.base_rotation).friction is e.friction
    # one contact only: the mapping's other frame is not a contact then
    single = analyzer.compute(q, v, contacts=preset.contacts[:1]).friction
    assert single.horizontal.area == pytest.approx(
        FrictionSetSolver(robot, preset.contacts[:1], frictions).compute(q, v).horizontal.area, rel=1e-9)
