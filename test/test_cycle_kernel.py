"""The cycle's compiled kernel (``core/_cycle_kernel.c``) against the analyzer's numpy code, its reference:
every number of the same evaluations, to round-off, on real robots, with the hand-over to the numpy code
where contacts are redundant checked to happen. The truth tests (test_truth.py, test_redundant.py, ...)
check both against constrained forward dynamics: they run with the kernel where it is built, and the CI
leg without a compiler runs them on the numpy code.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core import analyzer as analyzer_module
from comanip_ros.core import kernel as kernel_module
from comanip_ros.core.robots import PRESETS
from conftest import require_cycle_kernel
from oracle import consistent_velocity, kkt_com_acceleration
from states import robot_states

#: Relative agreement of the two codes (to each quantity's size): their sums run in other orders.
RTOL = 1e-12

FIELDS = ("matrix", "center", "radii", "axes", "volume", "Jtau", "horizontal_area", "com", "contact_velocity",
          "constraint_rank")


@pytest.fixture(autouse=True)
def statuses(monkeypatch) -> list:
    """The kernel's ``project`` with each call's status recorded (the number of rows, or FALLBACK)."""
    require_cycle_kernel()
    calls: list = []
    project = analyzer_module._project

    def recorded(*args):
        status = project(*args)
        calls.append(status)
        return status
    monkeypatch.setattr(analyzer_module, "_project", recorded)
    return calls


def numpy_analyzer(monkeypatch, *args, **kwargs) -> ManipulabilityAnalyzer:
    """An analyzer whose layouts go to the numpy code (the kernel is taken per layout, when it is made)."""
    with monkeypatch.context() as patch:
        patch.setattr(analyzer_module, "_project", None)
        analyzer = ManipulabilityAnalyzer(*args, **kwargs)
        analyzer.compute(np.asarray(args[0].neutral()))  # the default layout's buffers made here
    return analyzer


def assert_same(kernel_result, numpy_result) -> None:
    for name in FIELDS:
        got, want = np.asarray(getattr(kernel_result, name), float), np.asarray(getattr(numpy_result, name), float)
        scale = max(float(np.abs(want).max(initial=0.0)), 1e-300)
        if name == "contact_velocity":  # Jc v of a consistent v is round-off of |v|'s size
            scale = max(scale, float(np.abs(numpy_result.v).max()))
        np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * scale, err_msg=name)
    k, n = kernel_result.dynamics, numpy_result.dynamics
    for name in ("v", "gamma", "nle", "JcM", "Jc"):
        want = getattr(n, name)
        np.testing.assert_allclose(getattr(k, name), want, rtol=0, atol=RTOL * max(np.abs(want).max(), 1e-300),
                                   err_msg=f"dynamics.{name}")
    for got, want in zip(k.contact_wrench_map()[:2], n.contact_wrench_map()[:2]):  # the factor's solve
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * np.abs(want).max())


@pytest.mark.parametrize("name", [n for n, p in PRESETS.items() if p.contacts])
def test_every_preset_equals_the_numpy_code(robots, name, rng, monkeypatch, statuses):
    robot, contacts = robots[name], PRESETS[name].contacts
    compiled = ManipulabilityAnalyzer(robot, contacts)
    reference = numpy_analyzer(monkeypatch, robot, contacts)
    states = [q for _, _, q, _ in robot_states(robots, name, rng, 6)]
    states += [robot.random_configuration(rng) for _ in range(6)]  # any posture: the axes point anywhere
    for q in states:
        v = 0.3 * rng.normal(size=robot.nv)  # a measured velocity, not consistent with the contacts: projected
        statuses.clear()
        got = compiled.compute(q, v)
        assert statuses == [sum(c.rows for c in got.contacts)], "the kernel did not evaluate this state"
        want = reference.compute(q, v)
        assert statuses == [sum(c.rows for c in got.contacts)], "the numpy analyzer called the kernel"
        assert_same(got, want)


def test_a_fixed_base_in_contact_takes_the_general_form(monkeypatch, rng, statuses):
    """A fixed base with a contact: the CoM Jacobian's rows (not the centroidal E / m) in the kernel."""
    robot = PRESETS["panda"].load()
    contacts = (Contact("panda_link8", "point"),)
    compiled, reference = ManipulabilityAnalyzer(robot, contacts), numpy_analyzer(monkeypatch, robot, contacts)
    for _ in range(4):
        q = robot.random_configuration(rng)
        v = rng.normal(size=robot.nv)
        statuses.clear()
        got, want = compiled.compute(q, v), reference.compute(q, v)
        assert statuses == [3]
        assert_same(got, want)
        tau = rng.uniform(-1, 1, robot.num_actuated) * robot.effort_limits
        truth = kkt_com_acceleration(robot, contacts, q, got.dynamics.v, tau)
        np.testing.assert_allclose(got.Jtau @ tau + got.center, truth, rtol=1e-9, atol=1e-9 * np.linalg.norm(truth))


def test_redundant_contacts_are_handed_to_the_numpy_code(robots, rng, monkeypatch, statuses):
    """The same contact twice: a pivot of S_cc at round-off, so the kernel returns FALLBACK and the numpy
    code's eigenvalue pseudo-inverse goes on from the products the kernel made."""
    robot = robots["go2"]
    feet = PRESETS["go2"].contacts
    contacts = feet + feet[:1]
    compiled, reference = ManipulabilityAnalyzer(robot, contacts), numpy_analyzer(monkeypatch, robot, contacts)
    for _ in range(3):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, feet, q, rng)
        statuses.clear()
        got = compiled.compute(q, v)
        assert statuses == [analyzer_module._FALLBACK]
        assert got.constraint_rank == 12 < got.constraint_rows == 15
        assert_same(got, reference.compute(q, v))


def test_the_kernels_dynamics_pickle_with_their_contact_map(robots, rng):
    """A kernel-made ContactDynamics keeps crba's M and solves Jc M^-1 on first access; pickled (the node's
    friction worker is sent it) it carries Jc M^-1 instead of M, and gives the same contact wrench map."""
    import pickle

    robot, contacts = robots["talos"], PRESETS["talos"].contacts
    q = robot.random_configuration(rng)
    dynamics = ManipulabilityAnalyzer(robot, contacts).compute(q, 0.3 * rng.normal(size=robot.nv)).dynamics
    assert dynamics._JcM is None and dynamics._M is not None  # (the kernel's: not solved yet)
    back = pickle.loads(pickle.dumps(dynamics))
    assert back._M is None and back.model is None
    np.testing.assert_array_equal(back.JcM, dynamics.JcM)
    for got, want in zip(back.contact_wrench_map()[:2], dynamics.contact_wrench_map()[:2]):
        np.testing.assert_array_equal(got, want)


def test_a_dof_moving_no_mass_is_handed_to_the_numpy_code(monkeypatch, statuses):
    """A joint whose links weigh nothing (Talos' head, made massless): M is singular, so the kernel's
    factorisation of M stops at a zero pivot (SINGULAR) and the numpy code evaluates the cycle from
    computeMinverse, as it does without the kernel: the same numbers (not finite: no acceleration bounds a
    massless DoF)."""
    import pinocchio as pin

    robot = PRESETS["talos"].load()  # its own: its model is changed
    head = robot.model.getJointId("head_2_joint")
    robot.model.inertias[head] = pin.Inertia.Zero()
    contacts = PRESETS["talos"].contacts
    compiled, reference = ManipulabilityAnalyzer(robot, contacts), numpy_analyzer(monkeypatch, robot, contacts)
    q = PRESETS["talos"].standing_configuration(robot)
    statuses.clear()
    got, want = compiled.compute(q), reference.compute(q)
    assert statuses == [analyzer_module._SINGULAR]
    for name in FIELDS:  # (the CoM summed in another order: round-off)
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=RTOL, atol=0, err_msg=name)
    assert not np.all(np.isfinite(got.matrix))


def test_the_dof_tree_is_the_mass_matrix_sparsity(robots, rng):
    """The parents the kernel's factorisation of M follows: on every preset, M[i, j] is exactly zero
    wherever neither DoF supports the other, and each DoF's chain of parents ends at the root."""
    import pinocchio as pin

    for name in PRESETS:
        robot = robots[name]
        parent = analyzer_module.dof_parents(robot.model)
        assert parent is not None and parent.dtype == np.int64 and parent.shape == (robot.nv,), name
        supports = np.eye(robot.nv, dtype=bool)
        for k in range(robot.nv):
            j = parent[k]
            while j >= 0:
                assert j < k, name
                supports[k, j] = True
                j = parent[j]
        M = pin.crba(robot.model, robot.model.createData(), robot.random_configuration(rng))
        related = supports | supports.T
        assert not np.any(M[~related]), name
        assert np.count_nonzero(M[related]) > 0.9 * related.sum(), name  # (the relation is not too wide)


@pytest.mark.parametrize("name, contacts", [("talos", PRESETS["talos"].contacts),
                                            ("panda", (Contact("panda_link8", "point"),))])
def test_a_crba_that_leaves_no_kinematics_is_completed(name, contacts, robots, rng, monkeypatch, statuses):
    """Where crba's world convention does not leave the joint Jacobians and the CoM (the probe says so:
    an older Pinocchio), the kernel's cycle computes them itself: the same numbers, in the centroidal
    form (Talos) and the general one (a fixed base in contact: the CoM Jacobian's rows)."""
    robot = robots[name]
    usual = ManipulabilityAnalyzer(robot, contacts)
    monkeypatch.setattr(analyzer_module, "crba_fills_kinematics", lambda model: False)
    completed = ManipulabilityAnalyzer(robot, contacts)
    for q in [robot.random_configuration(rng) for _ in range(3)]:
        v = 0.3 * rng.normal(size=robot.nv)
        statuses.clear()
        got, want = completed.compute(q, v), usual.compute(q, v)
        rows = sum(c.rows for c in contacts)
        assert statuses == [rows, rows]
        assert_same(got, want)


def test_the_joint_acceleration_weighting_stays_numpy(robots, rng, statuses):
    """A non-diagonal weighting (eq. 21) is the numpy code's alone."""
    robot = robots["talos"]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts, "joint_accelerations")
    analyzer.compute(PRESETS["talos"].standing_configuration(robot))
    assert statuses == []


def test_the_kernel_refuses_sizes_beyond_its_bounds():
    """Sizes it was not written for, and a parent array that is not a tree's, are refused with an error
    naming them."""
    kernel = kernel_module.kernel
    arrays = [np.zeros(4)] * 13

    def project(l, nv, G=arrays[0], parent=np.full(4, -1)):
        return kernel.project(l, nv, 1, G, arrays[1], parent, *arrays[2:5], 1e-9, 1e-12, *arrays[5:12])
    with pytest.raises(ValueError, match="l = 0"):
        project(0, 3)
    with pytest.raises(ValueError, match="nv = 100000"):
        project(3, 100000)
    with pytest.raises(ValueError, match="G: 56 doubles needed"):
        project(3, 8)
    with pytest.raises(TypeError, match="parent: int64"):
        project(1, 1, np.zeros(5), np.zeros(1))
    with pytest.raises(TypeError, match="parent: int64"):
        project(1, 1, np.zeros(5), np.full(1, -1, dtype=np.int32))
    n = 2  # sizes that fit, but DoF 1 its own parent: its loops would not end
    fits = [np.zeros(s) for s in (5 * n, n * n, n, 3, n)] + [np.zeros(s) for s in (n * n, 5 * n, 5, 4, 4 * n, 9, 14)]
    with pytest.raises(ValueError, match=r"parent\[1\] = 1"):
        kernel.project(1, n, 1, fits[0], fits[1], np.array([-1, 1]), *fits[2:5], 1e-9, 1e-12, *fits[5:])
    with pytest.raises(ValueError, match=r"parent\[0\] = -2"):
        kernel.project(1, n, 1, fits[0], fits[1], np.array([-2, 0]), *fits[2:5], 1e-9, 1e-12, *fits[5:])
    with pytest.raises(TypeError, match="float64"):
        kernel.center(1, 1, np.zeros(3, np.float32), *arrays[:5])


def test_more_contact_rows_than_the_kernel_takes_go_to_the_numpy_code(robots, statuses):
    """A layout of more rows than the kernel's bound (eleven surface contacts, 66 rows) is not passed to it."""
    robot = robots["talos"]
    contacts = PRESETS["talos"].contacts[:1] * 11
    assert 6 * len(contacts) > kernel_module.kernel.MAX_ROWS
    e = ManipulabilityAnalyzer(robot, contacts).compute(PRESETS["talos"].standing_configuration(robot))
    assert statuses == [] and e.constraint_rank == 6 and np.all(np.isfinite(e.matrix))


def test_a_stale_build_is_not_used():
    """A build of another interface version (left by an older install) is refused, with a warning."""
    stale = types.ModuleType("_cycle_kernel")
    stale.VERSION, stale.__file__ = kernel_module.KERNEL_VERSION + 1, "stale.so"  # type: ignore[attr-defined]
    with pytest.warns(RuntimeWarning, match="stale.so is a build of another version of the cycle kernel"):
        assert kernel_module.usable(stale) is None
    assert kernel_module.usable(kernel_module.kernel) is kernel_module.kernel and kernel_module.usable(None) is None
