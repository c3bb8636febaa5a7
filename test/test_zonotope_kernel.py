"""The zonotope's compiled kernel (``feasible/_zonotope_kernel.c``) against the numpy code of
``feasible/zonotope.py``, its reference: every attribute of the same sets, to round-off, on real robots and
on the degenerate sets where the kernel leaves the work to the numpy code (each such hand-over is
checked to happen). ``test_zonotope.py`` checks both against truth from outside.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.feasible import zonotope as zonotope_module
from comanip_ros.core.robots import PRESETS
from comanip_ros.feasible.zonotope import torque_zonotope
from conftest import require_zonotope_kernel
from states import planar_robot, robot_states

#: Relative agreement of the two codes (to the set's size): their sums run in other orders.
RTOL = 1e-12


class Recorder:
    """The kernel with every call's function and result recorded (results: statuses and counts)."""

    def __init__(self, kernel):
        self.kernel, self.calls = kernel, []

    def __getattr__(self, name):
        value = getattr(self.kernel, name)
        if not callable(value):
            return value

        def call(*args):
            result = value(*args)
            self.calls.append((name, result))
            return result
        return call

    def last(self, name):
        """The result of the last call of ``name`` (None if there was none)."""
        return next((result for called, result in reversed(self.calls) if called == name), None)


@pytest.fixture(autouse=True)
def kernel(monkeypatch) -> Recorder:
    require_zonotope_kernel()
    recorder = Recorder(zonotope_module._kernel)
    monkeypatch.setattr(zonotope_module, "_kernel", recorder)
    return recorder


def attributes(z) -> dict:
    """Everything a caller can read of a zonotope (or of a planar robot's zonogon)."""
    h = z.horizontal if isinstance(z, zonotope_module.TorqueZonotope) else z
    read = {"generators": z.generators, "rank": z.rank, "normals": z.normals, "offsets": z.offsets,
            "vertices": z.vertices, "horizontal.vertices": h.vertices, "horizontal.area": h.area,
            "horizontal.guaranteed_acceleration": h.guaranteed_acceleration, "horizontal.normals": h.normals,
            "horizontal.offsets": h.offsets, "horizontal.generators": h.generators}
    if z.matrix is not None:
        read.update(s_in=z.s_in, s_out=z.s_out)
    if isinstance(z, zonotope_module.TorqueZonotope):
        cut = z.level_cut
        read.update({"volume": z.volume, "triangles": z.triangles, "level_cut.vertices": cut.vertices,
                     "level_cut.area": cut.area, "level_cut.guaranteed_acceleration": cut.guaranteed_acceleration})
    return read


def both(monkeypatch, J, tau_max, center, A=None):
    """The same set built on the kernel, and every attribute of it from the numpy code:
    ``(compiled zonotope, numpy attributes)``."""
    compiled = torque_zonotope(J, tau_max, center, A)
    with monkeypatch.context() as patch:
        patch.setattr(zonotope_module, "_kernel", None)
        expected = attributes(torque_zonotope(J, tau_max, center, A))
    return compiled, expected


def assert_agree(monkeypatch, J, tau_max, center, A=None, cut_rtol: float = RTOL):
    """Every attribute of the kernel's set equals the numpy code's, in the same order; the level cut's
    vertices to ``cut_rtol`` (Cramer's rule on two nearly parallel traces magnifies the round-off of
    their normals by one over the sine of their angle, down to 1e-7)."""
    compiled, expected = both(monkeypatch, J, tau_max, center, A)
    got = attributes(compiled)
    scale = max(float(np.abs(np.asarray(expected["vertices"]) - compiled.center).max()), 1e-300)
    for key, want in expected.items():
        value = got[key]
        if key in ("triangles", "rank"):
            np.testing.assert_array_equal(value, want, err_msg=key)
            continue
        want, value = np.asarray(want, dtype=float), np.asarray(value, dtype=float)
        assert value.shape == want.shape, (key, value.shape, want.shape)
        if key in ("horizontal.area", "volume", "level_cut.area"):  # (m/s^2)^2 and ^3
            np.testing.assert_allclose(value, want, rtol=RTOL, err_msg=key)
        elif key in ("normals", "horizontal.normals", "s_in", "s_out"):  # no unit
            np.testing.assert_allclose(value, want, rtol=0.0, atol=RTOL * max(1.0, float(np.abs(want).max())),
                                       err_msg=key)
        elif key == "level_cut.vertices" and len(want):
            # The same ring, possibly from another first vertex: where the plane meets an edge or a
            # vertex the cut comes from the facets' corners sorted about their mean, whose round-off
            # can move the start.
            start = int(np.argmin(np.abs(value - want[0]).max(axis=1)))
            np.testing.assert_allclose(np.roll(value, -start, axis=0), want, rtol=0.0, atol=cut_rtol * scale,
                                       err_msg=key)
        else:
            np.testing.assert_allclose(value, want, rtol=0.0, atol=RTOL * scale, err_msg=key)
    return compiled


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_the_kernel_equals_the_numpy_code_on_real_robots(robots, rng, monkeypatch, kernel, name):
    general = 0
    for robot, contacts, q, v in robot_states(robots, name, rng, 6):
        for weighting in ("torque_limits", "identity"):
            e = ManipulabilityAnalyzer(robot, contacts, weighting).compute(q, v)
            kernel.calls.clear()
            z = assert_agree(monkeypatch, e.Jtau, robot.torque_limits(), e.center, e.matrix, cut_rtol=1e-8)
            # The kernel did the work, except where a generator lies in a pair's plane (G1 has such
            # configurations): then the numpy code found it so too.
            status = kernel.last("facets")[0]
            assert (status == zonotope_module._FALLBACK) == (z._facets.keep is not None)
            assert kernel.last("zonogon")[0] >= 2
            if status == 0:
                general += 1
                assert kernel.last("level_cut")[0] >= 3
                assert {"inner_scale", "outer_scale"} <= {c for c, _ in kernel.calls}
    assert general >= 6  # of the 12 sets


READS = ("normals", "offsets", "vertices", "volume", "rank", "s_in", "s_out", "triangles", "level_cut", "horizontal",
         "horizontal_area")


@pytest.mark.parametrize("first", READS)
def test_the_kernels_group_is_kept_whatever_is_read_first(robots, rng, monkeypatch, first):
    """The kernel computes the facets with the half-spaces, the volume, the fan and the vertices (and the
    projection with its area, vertices and guaranteed acceleration): whichever attribute is read first,
    none of these is computed again by the numpy code, whose results would replace the kernel's one by
    one (seen: read s_out first, a set near the fan frame's margin got the kernel's vertices and numpy's
    fan, and 83 % of its triangles lay off the boundary)."""
    def refuse(name):
        def numpy_code(self):
            raise AssertionError(f"{type(self).__name__}.{name} was computed again by the numpy code")
        return numpy_code

    for cls, names in ((zonotope_module.TorqueZonotope, ("rank", "_halfspaces", "_fan", "_half", "vertices", "volume")),
                       (zonotope_module.Zonogon, ("area", "vertices", "guaranteed_acceleration"))):
        for name in names:
            monkeypatch.setattr(cls.__dict__[name], "function", refuse(name))
    for robot, contacts, q, v in robot_states(robots, "talos", rng, 2):
        e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
        z = torque_zonotope(e.Jtau, robot.torque_limits(), e.center, e.matrix)
        getattr(z, first)
        for name in READS:
            getattr(z, name)
        V, T = z.vertices, z.triangles
        on_facet = np.abs(V @ z.normals.T - z.offsets) <= 1e-9 * float(np.abs(V - z.center).max())
        assert all(np.any(on_facet[tri].all(axis=0)) for tri in T)  # every triangle in one facet


def test_negligible_and_parallel_generators_are_cleaned_by_the_kernel_as_by_numpy(robots, rng, monkeypatch):
    robot, contacts, q, v = robot_states(robots, "go2", rng, 2)[1]
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    tau_max = robot.torque_limits()
    # A zero column, a negligible one, joint 0 again (same and opposite direction, chained: 12 is
    # parallel to 0 and to 13), joint 4 twice.
    J = np.column_stack((e.Jtau, np.zeros(3), 1e-13 * e.Jtau[:, 1], 2.0 * e.Jtau[:, 0], -e.Jtau[:, 0],
                         0.5 * e.Jtau[:, 4], e.Jtau[:, 4]))
    limits = np.concatenate((tau_max, [3.0, 1.0, 0.5 * tau_max[0], 0.25 * tau_max[0], tau_max[4], tau_max[4]]))
    z = assert_agree(monkeypatch, J, limits, e.center, e.matrix)
    assert len(z.generators) == len(tau_max)


def test_the_kernel_hands_the_degenerate_sets_to_the_numpy_code(robots, rng, monkeypatch, kernel):
    robot, contacts, q, v = robot_states(robots, "go2", rng, 2)[1]
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    tau_max = robot.torque_limits()
    # A generator in the plane of two others: the facets (and everything after them) from numpy.
    J = e.Jtau.copy()
    J[:, 5] = 0.3 * J[:, 0] - 0.8 * J[:, 1]
    z = assert_agree(monkeypatch, J, tau_max, e.center, e.matrix)
    assert kernel.last("facets")[0] == zonotope_module._FALLBACK and z._facets.keep is not None
    # ... and tilted out of it by half the tolerance (still in the plane) or twice it (not any more).
    normal = np.cross(J[:, 0], J[:, 1])
    normal /= np.linalg.norm(normal)
    for sine, in_plane in ((0.5e-9, True), (2e-9, False)):
        tilted = J.copy()
        tilted[:, 5] += sine * np.linalg.norm(J[:, 5]) * normal
        z = assert_agree(monkeypatch, tilted, tau_max, e.center, e.matrix)
        assert (z._facets.keep is not None) == in_plane
        assert kernel.last("facets")[0] == (zonotope_module._FALLBACK if in_plane else 0)
    # A generator orthogonal to the fan frame's q: facets from the kernel, vertices from the corners.
    J = e.Jtau.copy()
    fan_q = zonotope_module.FAN_Q
    J[:, 3] -= (fan_q @ J[:, 3]) * fan_q
    z = assert_agree(monkeypatch, J, tau_max, e.center, e.matrix)
    assert kernel.last("facets")[0] == 1  # the facets from the kernel, the vertices from the corners
    assert z._facets.keep is None and z._fan is None and z.vertex_signs is None
    # Two generators parallel in the horizontal projection only: the projection from numpy.
    J = e.Jtau.copy()
    J[:2, 1] = -0.7 * J[:2, 0]
    J[2, 1] = J[2, 0] + 0.3 * np.abs(J).max()
    z = assert_agree(monkeypatch, J, tau_max, e.center, e.matrix)
    assert kernel.last("zonogon")[0] == zonotope_module._FALLBACK
    assert len(z.horizontal.generators) == len(tau_max) - 1


@pytest.mark.parametrize("height", ["through a vertex", "empty", "touching"])
def test_the_level_cut_at_the_edge_of_the_set(robots, rng, monkeypatch, kernel, height):
    """The plane z = 0 through a vertex (the numpy code's corners), missing the set (empty), and just
    touching it from below (within the length tolerance: a point, from the corners)."""
    robot, contacts, q, v = robot_states(robots, "go2", rng, 2)[1]
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    tau_max = robot.torque_limits()
    z = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix)
    top = z.vertices[np.argmax(z.vertices[:, 2])]
    shift = {"through a vertex": z.vertices[3, 2], "empty": top[2] + 1.0, "touching": top[2]}[height]
    center = e.center - np.array([0.0, 0.0, shift])
    kernel.calls.clear()
    compiled = assert_agree(monkeypatch, e.Jtau, tau_max, center, e.matrix)
    cut, answer = compiled.level_cut, kernel.last("level_cut")[0]
    if height == "empty":
        assert answer == zonotope_module._EMPTY and cut.is_empty and cut.guaranteed_acceleration == -np.inf
    elif height == "touching":
        assert answer == zonotope_module._FALLBACK and len(cut.vertices) == 1
    else:
        assert answer == zonotope_module._FALLBACK and len(cut.vertices) >= 3


@pytest.mark.parametrize("links", [4, 5, 7, 10])
def test_planar_robots_zonogons(rng, monkeypatch, links):
    robot = planar_robot(links)
    for _ in range(3):
        e = ManipulabilityAnalyzer(robot, ()).compute(robot.random_configuration(rng))
        assert_agree(monkeypatch, e.Jtau[:2], robot.torque_limits(), e.center[:2], e.matrix[:2, :2])


def test_flat_and_lower_rank_sets(rng, monkeypatch):
    """Rank 2 (a planar chain's set tilted in space), a segment, a point, two generators: the numpy
    code's branches, the kernel's projection and cleaning."""
    robot = planar_robot(5)
    e = ManipulabilityAnalyzer(robot, ()).compute(robot.random_configuration(rng))
    R = pin.rpy.rpyToMatrix(0.3, -0.5, 0.2)
    tau_max = robot.torque_limits()
    A = R @ e.matrix @ R.T
    c = np.array([0.1, -0.2, 0.05])
    assert assert_agree(monkeypatch, R @ e.Jtau, tau_max, c, A).rank == 2
    assert assert_agree(monkeypatch, np.outer([0.3, -0.2, 0.9], np.ones(3)), np.ones(3), c).rank == 1
    assert assert_agree(monkeypatch, np.zeros((3, 0)), np.zeros(0), c).rank == 0
    two = assert_agree(monkeypatch, np.array([[1.0, 0.2], [0.1, 1.0], [0.3, -0.4]]), np.ones(2), c)
    assert two.rank == 2


def test_random_generators_and_centres(rng, monkeypatch):
    """Random sets of 3 to 40 generators, some of them long and short together, centres in and out."""
    for m in (3, 4, 7, 12, 25, 40):
        for _ in range(3):
            G = rng.normal(size=(3, m)) * np.exp(rng.uniform(-3.0, 3.0, size=m))
            c = rng.normal(size=3) * np.abs(G).sum(axis=1) * rng.uniform(0.0, 1.2)
            L = rng.normal(size=(3, 3))
            assert_agree(monkeypatch, G, np.ones(m), c, L @ L.T + 0.1 * np.eye(3), cut_rtol=1e-8)


def test_the_same_order_where_signs_of_zeros_and_near_zeros_decide_it(rng, monkeypatch):
    """Vertices, level cuts and triangles come in the same order from both codes also where an exact
    zero's sign (small-integer generators: a cross product's -0.0 sorted a cut's first vertex to the
    other end) or a value within round-off of zero (a generator orthogonal to the fan frame's q: its
    turn; a flat set's ring) decides it. Found by an adversarial review: 201 of 3000, 15 of 400 and 10 %
    of such sets differed."""
    for _ in range(300):  # small integers: exact zeros in the crosses
        G = rng.integers(-3, 4, size=(3, 5)).astype(float)
        c = rng.uniform(-2.0, 2.0, size=3).round(1)
        assert_agree(monkeypatch, G, np.ones(5), c)
    fan_q = zonotope_module.FAN_Q
    for _ in range(150):  # q . g_3 within round-off of zero
        G = rng.normal(size=(3, 7))
        G[:, 3] -= (fan_q @ G[:, 3]) * fan_q
        assert_agree(monkeypatch, G, np.ones(7), rng.normal(size=3))
    for _ in range(100):  # flat: every generator in one plane
        basis = rng.normal(size=(3, 2))
        G = basis @ rng.normal(size=(2, int(rng.integers(2, 6))))
        assert assert_agree(monkeypatch, G, np.ones(G.shape[1]), np.zeros(3)).rank == 2


def test_s_out_of_a_thin_set_far_from_zero_acceleration(rng, monkeypatch):
    """s_out from v - c recomputed out of the vertices lost digits with |c| over the set's thickness
    (5.7e-11 relative at c_z = -100 and 1e-6 thickness): both codes take the vertices' offsets."""
    for thin in (1e-3, 1e-6):
        G = rng.normal(size=(3, 12))
        G[2] *= thin
        compiled, expected = both(monkeypatch, G, np.ones(12), np.array([0.2, -0.1, -100.0]), G @ G.T)
        assert compiled.s_out == pytest.approx(expected["s_out"], rel=1e-14)


def test_strided_inputs_are_read_as_well(robots, rng, monkeypatch, kernel):
    """Views with strides (a caller's columns, every other value) work on the kernel's path too."""
    robot, contacts, q, v = robot_states(robots, "go2", rng, 2)[1]
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    tau_max = robot.torque_limits()
    wide = np.zeros((6, 2 * len(tau_max)))
    wide[::2, ::2] = e.Jtau
    centre = np.repeat(e.center, 2)[::2]
    A = np.kron(e.matrix, np.ones((2, 2)))[::2, ::2]
    assert not centre.flags.c_contiguous and not A.flags.c_contiguous
    z = assert_agree(monkeypatch, wide[::2, ::2], np.repeat(tau_max, 2)[::2], centre, A)
    assert {"clean", "facets", "zonogon", "level_cut", "inner_scale", "outer_scale"} <= {c for c, _ in kernel.calls}
    np.testing.assert_allclose(z.vertices, torque_zonotope(e.Jtau, tau_max, e.center, e.matrix).vertices, rtol=1e-14)
    for generators, c in ((z.generators, centre), (z.generators[:, :2], centre[:2])):
        cls = zonotope_module.TorqueZonotope if generators.shape[1] == 3 else zonotope_module.Zonogon
        direct = cls(np.asfortranarray(generators), np.repeat(c, 2)[::2])
        reference = cls(generators, c)
        np.testing.assert_allclose(direct.vertices, reference.vertices, rtol=1e-14)


def test_the_kernel_refuses_short_buffers_and_wrong_calls(kernel):
    """Its functions check their buffers' sizes and types, their sizes and argument counts (an error,
    never a read or write past an array's end)."""
    kernel = kernel.kernel
    small, k = np.zeros(3), 5
    with pytest.raises(ValueError, match="doubles needed"):
        kernel.clean(np.zeros(3 * k), k, 1e-18, np.ones(3), small, small, small, small, small, small)
    with pytest.raises(TypeError, match="takes 10 arguments"):
        kernel.clean(np.zeros(3))
    with pytest.raises(ValueError, match="m >= 3"):
        kernel.facets(*([small] * 5), 2, small, 1e-9, small, small, 1e-10, *([small] * 8))
    for k in (-1, 2**40):
        with pytest.raises(ValueError, match="must be in 0"):
            kernel.zonogon(np.zeros(4), k, np.zeros(2), 1e-9, -1.0, *([np.zeros(40)] * 6))
    with pytest.raises(ValueError, match="must be in 0"):
        kernel.outer_scale(np.zeros(3), 2**61 + 1, np.zeros(3), np.eye(3))
    read_only = np.zeros(100)
    read_only.flags.writeable = False
    with pytest.raises((BufferError, ValueError), match="contiguous"):
        kernel.inner_scale(np.zeros(3), np.zeros(1), 1, np.eye(3).reshape(-1)[::2])
    with pytest.raises((BufferError, ValueError), match="not writable|read-only"):
        kernel.zonogon(np.zeros(4), 2, np.zeros(2), 1e-9, -1.0, read_only, read_only, read_only, read_only,
                       read_only, read_only)
    with pytest.raises(TypeError, match="float64 values needed"):
        kernel.inner_scale(np.zeros(3, dtype=np.float32), np.zeros(1), 1, np.eye(3))
    with pytest.raises(TypeError, match="float64 values needed"):
        kernel.outer_scale(np.zeros(3, dtype=np.int64), 1, np.zeros(3), np.eye(3))


def test_more_generators_than_the_kernel_takes_go_to_the_numpy_code(rng, monkeypatch, kernel):
    """Beyond the kernel's MAX_GENERATORS (it refuses them) the numpy code takes the set: shown with the
    bound lowered to 5, as 4097 generators would need 32 GiB in the numpy code."""
    monkeypatch.setattr(zonotope_module, "_KERNEL_MAX", 5)
    G = rng.normal(size=(6, 3))
    assert assert_agree(monkeypatch, G.T, np.ones(6), np.zeros(3)).rank == 3
    assert not {"clean", "zonogon"} & {c for c, _ in kernel.calls}
    assert zonotope_module.Zonogon(G[:, :2], np.zeros(2)).area > 0.0 and "zonogon" not in {c for c, _ in kernel.calls}
    with pytest.raises(ValueError, match="k = 4097: must be in 0 .. 4096"):
        kernel.kernel.zonogon(np.zeros(2 * 4097), 4097, np.zeros(2), 1e-9, -1.0, *([np.zeros(4 * 4097)] * 6))


def test_a_build_of_another_kernel_version_is_not_used(kernel):
    """A stale build left in place by an older install (its functions take other arguments) is refused,
    with a warning: the numpy code runs."""
    import types

    stale = types.ModuleType("_zonotope_kernel")
    stale.VERSION, stale.__file__ = zonotope_module.KERNEL_VERSION + 1, "stale.so"
    with pytest.warns(RuntimeWarning, match="stale.so is a build of another version of the zonotope kernel"):
        assert zonotope_module.usable(stale) is None
    assert zonotope_module.usable(kernel.kernel) is kernel.kernel and zonotope_module.usable(None) is None
