"""The feasible sets at their limits (issue 20): no contact in force, extreme friction coefficients and
soles, extreme effort limits, zonotopes of many generators, and the accuracy of the friction set's
guaranteed acceleration.

The truths are independent of the code under test: ``scipy.optimize.linprog`` on the LP written here
from the set's arrays (``Jtau``, ``Lambda``, ``lambda_0``, ``C``, ``d``: the dynamics, not what is under
test), the contact rows of the limits written by hand, brute-force determinants.
"""

from __future__ import annotations

import math
import tracemalloc
import warnings

import numpy as np
import pytest
from scipy.optimize import linprog, minimize_scalar

from comanip_ros import ManipulabilityAnalyzer, RobotModel
from comanip_ros.feasible.friction import FrictionSet, friction_set
from comanip_ros.core.model import MAX_EFFORT_LIMIT, MAX_LIMIT_SPREAD
from comanip_ros.core.robots import PRESETS
from comanip_ros.feasible.wrench_cone import ContactFriction
from comanip_ros.feasible import zonotope_math as zonotope_math, generators as generators_module
from comanip_ros.feasible import zonotope as zonotope_module
from comanip_ros.feasible.zonotope import MAX_FACET_GENERATORS, TorqueZonotope, Zonogon
from comanip_ros.exceptions import ComanipError, ConfigurationError, ContactError, SetTooLargeError, TorqueLimitError
from comanip_ros.pipeline.friction import friction_numbers
from conftest import require_zonotope_kernel
from planar import planar_chain_urdf
from states import robot_states

# ---------------------------------------------------------------------------------------------- truths


def lp_support(F: FrictionSet, u: np.ndarray, C=None, d=None, level: bool = False, point: bool = False):
    """``max u . cddot_xy`` over the torques of the box whose wrenches satisfy ``C lambda <= d`` (the
    set's own rows by default), with ``cddot_z = 0`` when ``level``: one linprog (HiGHS, a new model).
    With ``point``, also the maximiser's ``cddot_xy``."""
    C = F.C if C is None else C
    d = F.d if d is None else d
    r = F.null.shape[1]
    A = np.hstack((C @ F.Lambda, C @ F.null))
    b = d - C @ F.lambda_0
    cost = np.concatenate((u @ F.Jtau[:2], np.zeros(r)))
    bounds = [(-t, t) for t in F.tau_max] + [(None, None)] * r
    extra = {}
    if level:
        extra = dict(A_eq=np.concatenate((F.Jtau[2], np.zeros(r)))[None], b_eq=[-F.center[2]])
    res = linprog(-cost, A_ub=A if len(A) else None, b_ub=b if len(A) else None, bounds=bounds, method="highs",
                  options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}, **extra)
    assert res.status == 0, res.message
    h = float(-res.fun + u @ F.center[:2])
    if not point:
        return h
    return h, F.Jtau[:2] @ res.x[:len(F.tau_max)] + F.center[:2]


def unit(theta: float) -> np.ndarray:
    return np.array([math.cos(theta), math.sin(theta)])


def shoelace(x: np.ndarray, y: np.ndarray) -> float:
    return 0.5 * float(np.sum(x * np.roll(y, -1) - y * np.roll(x, -1)))


def lp_area(F: FrictionSet, C=None, d=None, n: int = 360) -> tuple[float, float]:
    """``(inner, outer)`` areas of the horizontal projection of ``{C lambda <= d}`` from support LPs in
    ``n`` directions: the polygon of the support points (inside the set) and that of the support lines
    (around it) bound the true area."""
    th = 2 * math.pi * np.arange(n) / n
    found = [lp_support(F, unit(t), C, d, point=True) for t in th]
    h = np.array([f[0] for f in found])
    points = np.array([f[1] for f in found])  # counter-clockwise, as their directions
    # Consecutive support lines (cos t, sin t) . x = h meet at the outer polygon's corners.
    t2, h2 = np.roll(th, -1), np.roll(h, -1)
    det = np.sin(t2 - th)
    x = (h * np.sin(t2) - h2 * np.sin(th)) / det
    y = (h2 * np.cos(th) - h * np.cos(t2)) / det
    return shoelace(points[:, 0], points[:, 1]), shoelace(x, y)


def lp_guaranteed(F: FrictionSet, level: bool = False, n: int = 240) -> float:
    """The guaranteed acceleration ``min_u h(u)`` over unit directions of the projection (or the level
    cut), by independent LPs: a grid of ``n`` directions, then a bounded scalar minimisation about the
    three lowest (the support function is piecewise sinusoidal in the angle: each minimum is in one
    grid step of a grid point)."""
    th = 2 * math.pi * np.arange(n) / n
    h = np.array([lp_support(F, unit(t), level=level) for t in th])
    best = float(h.min())
    step = 2 * math.pi / n
    for i in np.argsort(h)[:3]:
        res = minimize_scalar(lambda t: lp_support(F, unit(t), level=level), bounds=(th[i] - step, th[i] + step),
                              method="bounded", options={"xatol": 1e-9})
        best = min(best, float(res.fun))
    return best


# ---------------------------------------------------------------------------------------------- item 1


@pytest.mark.parametrize("name", ["talos", "go2"])
def test_no_contact_friction_set_is_gravity_alone(robots, name):
    """No contact in force (a trot's flight phase): every torque gives the same CoM acceleration, gravity
    (Pinocchio's, world -z) plus round-off. The friction set is that point, not empty; every attribute the
    node and the bag tools read answers, consistently with the zonotope of the same evaluation."""
    robot = robots[name]
    q = PRESETS[name].standing_configuration(robot)
    e = ManipulabilityAnalyzer(robot, contacts=[], frictions=ContactFriction()).compute(q)
    F, Z = e.friction, e.feasible
    gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    size = 1e-9 * float(np.linalg.norm(gravity))
    assert np.allclose(e.center, gravity, atol=size)
    assert not F.empty and F.violation is None and F.most_violated is None and F.contact_violations is None
    h = F.horizontal
    assert h.area == 0.0 and h.outer_area <= size
    assert len(h.vertices) == 1 and np.allclose(h.vertices[0], gravity[:2], atol=size)
    assert abs(h.guaranteed_acceleration) <= size
    assert abs(h.guaranteed_acceleration - Z.horizontal.guaranteed_acceleration) <= size
    assert abs(h.area - Z.horizontal_area) <= size ** 2
    # Gravity alone cannot hold the CoM height: the level cut is empty, as the zonotope's.
    assert Z.level_cut.is_empty
    cut = F.level_cut
    assert cut.is_empty and cut.area == 0.0 and cut.guaranteed_acceleration == -math.inf
    # The 3-D set: the point.
    P = F.polytope()
    assert P.rank == 0 and P.volume == 0.0 and len(P.triangles) == 0 and not P.is_empty
    assert np.allclose(P.vertices, gravity, atol=size)
    assert np.allclose(F.support_points(np.eye(3)), gravity, atol=size)
    assert F.support([0.0, 0.0, 1.0]) == pytest.approx(gravity[2], abs=size)
    # Every vertex of the zonotope (round-off around the point) is the friction set's point.
    assert np.allclose(Z.vertices, gravity, atol=size)
    numbers = friction_numbers(F, polytope=True)
    assert not numbers.empty and numbers.area == 0.0 and abs(numbers.guaranteed_acceleration) <= size
    assert numbers.level_cut_area == 0.0 and numbers.level_cut_guaranteed_acceleration == -math.inf
    assert numbers.vertices.shape == (1, 2) and numbers.polytope[0].shape == (1, 3)


def test_friction_set_arrays_without_contacts_or_torques():
    """The constructor with zero contact rows (l = 0) or zero torques (k = 0): the empty dimension beside
    an inferred one is read, not refused by numpy; sizes that do not fit still are (ConfigurationError)."""
    F = FrictionSet(np.ones((3, 2)), [0.0, 0.0, -9.81], [1.0, 2.0], np.zeros((0, 2)), np.zeros(0),
                    np.zeros((0, 0)), np.zeros(0))
    assert F.C.shape == (0, 0) and not F.empty
    # With no row F = Z: the generators (1, 1, 1) and (2, 2, 2) are parallel, a segment of half-length 3.
    assert F.horizontal.area == pytest.approx(0.0, abs=1e-9)
    assert F.support([1.0, 0.0, 0.0]) == pytest.approx(3.0)
    G = FrictionSet(np.zeros((3, 0)), [0.0, 0.0, -9.81], np.zeros(0), np.zeros((0, 0)), np.zeros(0),
                    np.zeros((0, 0)), np.zeros(0))
    assert G.Lambda.shape == (0, 0) and not G.empty and G.horizontal.area == 0.0
    with pytest.raises(ConfigurationError):
        FrictionSet(np.ones((3, 2)), [0.0, 0.0, -9.81], [1.0, 2.0], np.zeros((0, 2)), np.zeros(0),
                    np.ones((2, 1)), np.zeros(2))


# ---------------------------------------------------------------------------------------------- item 2


@pytest.mark.parametrize("mu", [1e11, 3e11, 1e15, 1e200, 1e300])
def test_huge_mu_is_the_unilateral_limit(talos, mu):
    """Talos standing, ``mu -> inf``: every force in the pyramid ``|f_t| <= mu f_z`` satisfies the limit
    rows ``f_z >= 0`` (and the centre of pressure in the sole); the area converges to the limit set's,
    computed here by independent LPs on the limit's rows, written by hand. Before, the unilateral and
    centre-of-pressure rows were lost to round-off beyond about 3e11 (721.9 and 919.1 (m/s^2)^2 instead of
    610.9)."""
    robot, q = talos
    contacts = PRESETS["talos"].contacts
    F = friction_set(robot, q, None, contacts, ContactFriction(mu=mu))
    X, Y = 0.1, 0.05  # the default sole
    block = np.array([[0, 0, -1, 0, 0, 0],  # f_z >= 0
                      [0, 0, -Y, -1, 0, 0], [0, 0, -Y, 1, 0, 0],  # |tau_x| <= Y f_z
                      [0, 0, -X, 0, -1, 0], [0, 0, -X, 0, 1, 0]], dtype=float)  # |tau_y| <= X f_z
    C = np.zeros((10, 12))
    C[:5, :6], C[5:, 6:] = block, block
    inner, outer = lp_area(F, C, np.zeros(10))
    area = F.horizontal.area
    assert inner * (1 - 2e-3) <= area <= outer * (1 + 1e-9), (inner, area, outer)
    assert F.horizontal.outer_area >= inner * (1 - 1e-6)


@pytest.mark.parametrize("size", [1e12, 1e100, 1e300])
def test_huge_soles_are_the_resultant_friction_limit(talos, size):
    """Talos standing, soles of half-extent ``size`` m: the centre-of-pressure rows hold any moment, the
    yaw rows tend to ``Y |f_x| + X |f_y| <= mu (X + Y) f_z`` (implied by the friction on the resultant): the
    limit is the resultant's pyramid ``|f_x|, |f_y| <= mu / sqrt 2 f_z`` and ``f_z >= 0``, by hand. Before,
    790.4 at 1e12 m and 919.1 at 1e300 m instead of 773.9."""
    robot, q = talos
    contacts = PRESETS["talos"].contacts
    F = friction_set(robot, q, None, contacts, ContactFriction(half_length=size, half_width=size))
    m = 0.7 / math.sqrt(2.0)
    block = np.array([[-1, 0, -m, 0, 0, 0], [1, 0, -m, 0, 0, 0], [0, -1, -m, 0, 0, 0], [0, 1, -m, 0, 0, 0],
                      [0, 0, -1, 0, 0, 0]], dtype=float)
    C = np.zeros((10, 12))
    C[:5, :6], C[5:, 6:] = block, block
    inner, outer = lp_area(F, C, np.zeros(10))
    area = F.horizontal.area
    assert inner * (1 - 2e-3) <= area <= outer * (1 + 1e-9), (inner, area, outer)


def test_huge_minimum_force_is_empty(talos):
    """``f_min`` far beyond what the torques can push (1e12, 1e300 N): no torque keeps the contacts, and
    the violation is about ``f_min`` (the scaled rows must not hand HiGHS a bound it reads as none)."""
    robot, q = talos
    contacts = PRESETS["talos"].contacts
    for f_min in (1e12, 1e300):
        F = friction_set(robot, q, None, contacts, ContactFriction(f_min=f_min))
        assert F.empty and F.horizontal.is_empty
        assert F.violation == pytest.approx(f_min, rel=1e-6)


def test_contact_rows_that_overflow_are_refused():
    """Values whose rows overflow floating point are refused with a ContactError naming them."""
    for kwargs in (dict(mu=1e300, half_length=1e10), dict(half_length=1e308, half_width=1e308),
                   dict(mu=1e200, sole_offset=(1e200, 0.0, 0.0))):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # (no overflow warning on the way)
            with pytest.raises(ContactError, match="overflow") as info:
                ContactFriction(**kwargs)
        assert "mu (" in str(info.value) and "half_length (" in str(info.value)


# ---------------------------------------------------------------------------------------------- item 15


#: ``(robot, seed, index)``: the ``index``-th state of ``robot_states(robots, robot, default_rng(seed), ...)``
#: (0: standing still). Beside the standing ones, states where the area criterion alone left the
#: guaranteed acceleration more than 1e-3 low (found by a scan of 120 states): Talos's third state of
#: the suite's seed (level cut, 1.5e-3), Talos seed 3 (projection, 1.2e-3), Go2 seed 3 (projection, 1.3e-3).
ACCURACY_CASES = [("talos", 0, 0), ("go2", 0, 0), ("talos", 20170529, 2), ("talos", 3, 1), ("go2", 3, 8)]


@pytest.mark.parametrize("level", [False, True], ids=["projection", "level_cut"])
@pytest.mark.parametrize("case", ACCURACY_CASES, ids=["-".join(map(str, c)) for c in ACCURACY_CASES])
def test_guaranteed_acceleration_to_the_tolerance(robots, case, level):
    """The guaranteed acceleration (``~/feasible/guaranteed_acceleration``) within the set's tolerance
    (relative) of the true ``min_u h(u)``, from independent LPs, for the projection and the level cut;
    ``outer_guaranteed_acceleration`` bounds the truth from above. Before, the polygon was refined for
    its area only, and its edge nearest the origin was left up to 1.5e-3 low at the default 1e-3."""
    name, seed, index = case
    robot, contacts, q, v = robot_states(robots, name, np.random.default_rng(seed), index + 1)[index]
    truth = None
    for tolerance in (1e-3, 1e-4):
        F = friction_set(robot, q, v, contacts, tolerance=tolerance)
        polygon = F.level_cut if level else F.horizontal
        if truth is None:  # (the same set whatever the tolerance: its truth once)
            truth = lp_guaranteed(F, level)
            assert truth > 0.0  # the origin inside: the guaranteed acceleration is min_u h(u)
        a = polygon.guaranteed_acceleration
        assert a <= truth * (1 + 1e-7)  # an inner polygon: a lower bound
        assert (truth - a) / truth <= tolerance, (tolerance, a, truth)
        assert polygon.converged
        assert polygon.outer_guaranteed_acceleration >= truth * (1 - 1e-7)  # an upper bound


# ---------------------------------------------------------------------------------------------- item 14 (friction)


@pytest.mark.parametrize("bad", ["a", b"1", [1.0], -1.0, 0.0, math.inf, math.nan, True])
def test_polytope_tolerance_refused_with_the_package_error(talos, bad):
    robot, q = talos
    F = friction_set(robot, q, None, PRESETS["talos"].contacts)
    with pytest.raises(ConfigurationError, match="tolerance"):
        F.polytope(bad)
    with pytest.raises(ConfigurationError, match="tolerance"):
        friction_set(robot, q, None, PRESETS["talos"].contacts, tolerance=bad if bad != 0.0 else -1.0)
    assert issubclass(ConfigurationError, ComanipError)


# ---------------------------------------------------------------------------------------------- item 3


@pytest.mark.parametrize("value", [1e300, 1e160, 1e13])
def test_effort_limits_beyond_the_bound_are_refused_naming_the_joint(talos, value):
    """An effort limit of 1e300 N m gave radii 0, an area NaN, then ``ValueError: A must be finite`` from
    ``e.feasible``: every use of the limits now refuses it with the package's TorqueLimitError, naming the
    joint (the torque-limit weighting, the zonotope and the friction set of another weighting)."""
    robot, q = talos
    e = _refused_by_every_use_of_the_limits(robot, q, robot.actuated_names[3], value, "at most")
    assert np.all(np.isfinite(e.radii)) and e.radii.min() > 0.0  # (this weighting does not use limits)


def _refused_by_every_use_of_the_limits(robot, q, joint: str, value: float, why: str):
    """With ``joint``'s limit at ``value``: the torque-limit weighting, the zonotope and the friction set of
    another weighting each refuse it, naming the joint (``why`` in the weighting's message); that other
    weighting's ellipsoid, which does not use the limits."""
    contacts = PRESETS["talos"].contacts
    robot.set_effort_limits({joint: value})
    try:
        with pytest.raises(TorqueLimitError, match=f"'{joint}'") as info:
            ManipulabilityAnalyzer(robot, contacts, "torque_limits").compute(q)
        assert info.value.joints == [joint] and why in str(info.value)
        e = ManipulabilityAnalyzer(robot, contacts, "identity").compute(q)
        with pytest.raises(TorqueLimitError, match=f"'{joint}'"):
            e.feasible
        with pytest.raises(TorqueLimitError, match=f"'{joint}'"):
            friction_set(robot, q, None, contacts)
    finally:
        robot.set_effort_limits({})
    return e


def test_effort_limit_at_the_bound_is_answered(talos):
    """At the bound the answers are finite: one joint there (the others within MAX_LIMIT_SPREAD of it), its
    generator is its column of ``Jtau`` times the limit (the support along a direction, an independent sum);
    every joint there, the ellipsoid's radii and the zonotope's volume are those of unit limits scaled by the
    bound (and its cube), not overflowed."""
    robot, q = talos
    joint = robot.actuated_names[3]
    contacts = PRESETS["talos"].contacts
    d = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    names = {name.split("[")[0] for name in robot.actuated_names}
    try:
        robot.set_effort_limits({**{name: MAX_EFFORT_LIMIT / MAX_LIMIT_SPREAD for name in names},
                                 joint: MAX_EFFORT_LIMIT})
        e = ManipulabilityAnalyzer(robot, contacts, "torque_limits").compute(q)
        assert np.all(np.isfinite(e.radii)) and math.isfinite(e.horizontal_area)
        Z = e.feasible
        tau = robot.torque_limits()
        assert Z.support(d) == pytest.approx(d @ e.center + np.abs(d @ (e.Jtau * tau)).sum(), rel=1e-12)
        assert math.isfinite(Z.volume) and math.isfinite(Z.horizontal_area)
        robot.set_effort_limits({name: 1.0 for name in names})
        unit_e = ManipulabilityAnalyzer(robot, contacts, "torque_limits").compute(q)
        unit_volume = unit_e.feasible.volume
        robot.set_effort_limits({name: MAX_EFFORT_LIMIT for name in names})
        e = ManipulabilityAnalyzer(robot, contacts, "torque_limits").compute(q)
        assert np.allclose(e.radii, MAX_EFFORT_LIMIT * unit_e.radii, rtol=1e-9)
        assert e.feasible.volume == pytest.approx(MAX_EFFORT_LIMIT ** 3 * unit_volume, rel=1e-9)
    finally:
        robot.set_effort_limits({})


@pytest.mark.parametrize("value", [1e8, 1e10, 1e12])
def test_one_effort_limit_far_above_the_others_is_refused_naming_the_joint(talos, value):
    """One joint at 1e8 .. 1e12 N m beside Talos's 1 to 300: the others' generators fell below the
    zonotope's tolerance and were dropped without a word (at 1e8 0.1 % of the volume lost, at 1e12 a
    segment: rank 1, volume 0). Beyond MAX_LIMIT_SPREAD times the smallest limit, every use of the limits
    refuses it with a TorqueLimitError naming the joint."""
    robot, q = talos
    _refused_by_every_use_of_the_limits(robot, q, robot.actuated_names[3], value,
                                        f"within {MAX_LIMIT_SPREAD:g} times the smallest")


def test_one_effort_limit_at_the_spread_bound_keeps_every_generator(talos):
    """At MAX_LIMIT_SPREAD times the smallest limit (Talos: 1 N m, so 1e6 N m on one joint) the zonotope is
    whole: its volume and horizontal area are the brute-force sums over all the generators (the
    determinants of every triple, the cross products of every pair)."""
    robot, q = talos
    joint = robot.actuated_names[3]
    contacts = PRESETS["talos"].contacts
    robot.set_effort_limits({joint: MAX_LIMIT_SPREAD * float(robot.torque_limits().min())})
    try:
        e = ManipulabilityAnalyzer(robot, contacts, "identity").compute(q)
        Z = e.feasible
        G = (e.Jtau * robot.torque_limits()).T
    finally:
        robot.set_effort_limits({})
    assert Z.rank == 3
    assert Z.volume == pytest.approx(brute_volume(G), rel=1e-9)
    P = G[:, :2]
    pairs = np.abs(np.multiply.outer(P[:, 0], P[:, 1]) - np.multiply.outer(P[:, 1], P[:, 0]))
    assert Z.horizontal_area == pytest.approx(4.0 * float(np.triu(pairs, 1).sum()), rel=1e-9)


def test_a_result_keeps_the_torque_limits_of_its_evaluation(talos):
    """``e.feasible`` and ``e.friction`` are made on first access, from the torque limits the evaluation was
    computed with: a change of the model's limits between ``compute()`` and that access leaves the earlier
    result as it was (before, the zonotope took the limits of the moment it was first read). The truth:
    the support of the zonotope of the evaluation's limits, a sum written here."""
    robot, q = talos
    contacts = PRESETS["talos"].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts, "identity")
    joint = robot.actuated_names[3]
    tau = robot.torque_limits()
    d = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    early, also_early = analyzer.compute(q), analyzer.compute(q)
    try:
        robot.set_effort_limits({joint: 4.0 * float(tau[3])})  # a valid change ...
        later = analyzer.compute(q)
        robot.set_effort_limits({joint: 1e300})  # ... and one refused where the limits are used
        truth = d @ early.center + np.abs(d @ (early.Jtau * tau)).sum()
        assert early.feasible.support(d) == pytest.approx(truth, rel=1e-12)
        assert np.array_equal(also_early.friction.tau_max, tau)
        changed = tau.copy()
        changed[3] *= 4.0
        assert later.feasible.support(d) == pytest.approx(
            d @ later.center + np.abs(d @ (later.Jtau * changed)).sum(), rel=1e-12)
        with pytest.raises(TorqueLimitError, match=f"'{joint}'"):
            analyzer.compute(q).feasible
    finally:
        robot.set_effort_limits({})
    with pytest.raises(ValueError, match="read-only"):  # (an in-place change would escape the results' copy)
        robot.effort_limits[3] = 1.0


def test_effort_limit_in_the_urdf_beyond_the_bound_is_refused():
    """A URDF's own ``<limit effort="1e300">`` (not an override) is refused where the limits are used."""
    robot = RobotModel.from_urdf(planar_chain_urdf(3, effort=1e300), floating_base=False, passive_joints=("joint1",))
    with pytest.raises(TorqueLimitError, match="'joint2'"):
        robot.torque_limits()
    robot.set_effort_limits({"joint2": 5.0, "joint3": 5.0})
    assert np.all(robot.torque_limits() == 5.0)


# ---------------------------------------------------------------------------------------------- item 14


def brute_volume(G: np.ndarray) -> float:
    """``8 sum_{i<j<l} |det(g_i, g_j, g_l)|`` by the determinants: ``8 / 3 sum_{i<j} sum_l`` (every triple
    three times, ``l = i, j`` giving 0), one ``i`` at a time."""
    total = 0.0
    for i in range(len(G) - 1):
        X = np.cross(G[i], G[i + 1:])  # g_i x g_j, j > i
        total += float(np.abs(X @ G.T).sum())  # |(g_i x g_j) . g_l|
    return 8.0 / 3.0 * total


@pytest.mark.parametrize("code", ["compiled", "numpy"])
def test_many_generators_volume_and_projection_in_bounded_memory(rng, monkeypatch, code):
    """1,000 generators: the volume needed 3.7 GiB (the facets' O(m^3) signs) and failed with a
    MemoryError on smaller machines; now it is computed without the facets, in less than 128 MiB traced,
    and equals the brute-force determinant sum (450 generators, in blocks of 50 generators' shadows).
    Both codes: the numpy one (an install without a C compiler) took 570 MB, its pairs' index tables."""
    if code == "compiled":
        require_zonotope_kernel()
    else:
        monkeypatch.setattr(zonotope_module, "_kernel", None)
    G = rng.normal(size=(450, 3))
    Z = TorqueZonotope(G, np.zeros(3))
    assert Z.rank == 3
    with monkeypatch.context() as patch:
        patch.setattr(zonotope_module, "_VOLUME_BLOCK", 8 * 450 * 50)
        assert Z.volume == pytest.approx(brute_volume(G), rel=1e-10)
    P = G[:, :2]
    pairs = np.abs(np.multiply.outer(P[:, 0], P[:, 1]) - np.multiply.outer(P[:, 1], P[:, 0]))
    assert Z.horizontal_area == pytest.approx(4.0 * float(np.triu(pairs, 1).sum()), rel=1e-10)
    # A scaled copy: volume times s^3 (and the scale of the 1,000 generators' brute force, on a subset).
    big = rng.normal(size=(1000, 3))
    Z = TorqueZonotope(big, np.zeros(3))
    tracemalloc.start()
    try:
        volume = Z.volume
        area = Z.horizontal_area
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 128 * 2 ** 20, peak / 2 ** 20
    # (the brute force at this size takes seconds: the scaling laws instead)
    assert TorqueZonotope(2.0 * big, np.zeros(3)).volume == pytest.approx(8.0 * volume, rel=1e-12)
    assert TorqueZonotope(2.0 * big, np.zeros(3)).horizontal_area == pytest.approx(4.0 * area, rel=1e-12)


def test_the_numpy_codes_blocks_give_the_whole_products_values(rng, monkeypatch):
    """Beyond ``CACHED_PAIRS`` generators the numpy code makes the pairs' cross products and the zonogon's
    edge widths in blocks: the same cleaned generators (parallel ones merged), rank, volume and projection
    as the whole products, to round-off. Blocks of a few rows here (the bounds lowered), so that every
    block boundary is crossed; two pairs of parallel generators, one of them split by a boundary."""
    monkeypatch.setattr(zonotope_module, "_kernel", None)
    G = rng.normal(size=(60, 3))
    G[17], G[40] = 2.5 * G[3], -0.5 * G[29]  # parallel to earlier ones: merged
    whole = TorqueZonotope(G, np.zeros(3))
    expected = (whole.generators, whole.rank, whole.volume, whole.horizontal.generators, whole.horizontal_area)
    assert len(expected[0]) == 58
    planar = Zonogon(G[:, :2], np.zeros(2))  # (its parallel generators merged by the zonogon itself)
    planar_expected = (planar.generators, planar.area)
    assert len(planar_expected[0]) == 58
    for module in (zonotope_math, generators_module):
        monkeypatch.setattr(module, "CACHED_PAIRS", 8)
    monkeypatch.setattr(zonotope_math, "PAIR_BLOCK", 24 * 60 * 7)  # 7 rows a block
    monkeypatch.setattr(generators_module, "PAIR_BLOCK", 8 * 60 * 7)
    blocked = TorqueZonotope(G, np.zeros(3))
    assert np.allclose(blocked.generators, expected[0], rtol=1e-13, atol=1e-13)
    assert blocked.rank == 3 and blocked.volume == pytest.approx(expected[2], rel=1e-12)
    assert np.allclose(blocked.horizontal.generators, expected[3], rtol=1e-13, atol=1e-13)
    assert blocked.horizontal_area == pytest.approx(expected[4], rel=1e-12)
    planar = Zonogon(G[:, :2], np.zeros(2))
    assert np.allclose(planar.generators, planar_expected[0], rtol=1e-13, atol=1e-13)
    assert planar.area == pytest.approx(planar_expected[1], rel=1e-12)


def test_many_generators_flat_and_facets_refused(rng):
    """Beyond MAX_FACET_GENERATORS the facets and what is made of them raise SetTooLargeError (a
    ComanipError and a ValueError) naming the count and the bound; coplanar generators have rank 2 and
    volume 0 without them, as below the bound."""
    m = MAX_FACET_GENERATORS + 1
    flat = np.column_stack((rng.normal(size=(m, 2)), np.zeros(m))) @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    Z = TorqueZonotope(flat, np.ones(3))
    assert Z.rank == 2 and Z.volume == 0.0
    tipped = np.vstack((flat, [[0.0, 0.0, 1.0]]))
    assert TorqueZonotope(tipped, np.zeros(3)).rank == 3
    Z = TorqueZonotope(rng.normal(size=(m, 3)), np.zeros(3), np.eye(3))
    for name in ("normals", "offsets", "vertices", "triangles", "level_cut", "s_in", "s_out"):
        with pytest.raises(SetTooLargeError, match=f"{m} generators.*at most {MAX_FACET_GENERATORS}"):
            getattr(Z, name)
    with pytest.raises(SetTooLargeError):
        Z.contains(np.zeros(3))
    assert issubclass(SetTooLargeError, ComanipError) and issubclass(SetTooLargeError, ValueError)
    # At the bound everything is computed (and the volume is the facets' one).
    G = rng.normal(size=(MAX_FACET_GENERATORS, 3))
    Z = TorqueZonotope(G, np.zeros(3))
    assert len(Z.normals) == MAX_FACET_GENERATORS * (MAX_FACET_GENERATORS - 1)
    assert Z.volume == pytest.approx(brute_volume(G), rel=1e-10)
