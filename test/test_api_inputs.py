"""The Python API under bad or unusual input (issue 9): every bad value raises a ComanipError
subclass naming it; URDFs in any XML encoding load; the ellipsoid does not depend on the base
position. Real models of example-robot-data."""

import math

import numpy as np
import pytest

from comanip_ros import (
    ComanipError,
    ConfigurationError,
    Contact,
    ContactError,
    ManipulabilityAnalyzer,
    ModelError,
    RobotModel,
    UnknownFrameError,
    UnknownJointError,
    Weighting,
    WeightingError,
)
from comanip_ros.core.robots import PRESETS

FEET = (Contact("left_sole_link", "surface"), Contact("right_sole_link", "surface"))


@pytest.fixture(scope="module")
def talos():
    robot = PRESETS["talos"].load()
    return robot, PRESETS["talos"].standing_configuration(robot)


@pytest.fixture(scope="module")
def talos_urdf():
    return PRESETS["talos"].urdf_path().read_text(encoding="utf-8")


# ---------------------------------------------------------------------------- item 15
@pytest.mark.parametrize("weighting", ["torque_limits", Weighting("joint_accelerations", joint_weights=1.0)])
@pytest.mark.parametrize("contacts", [FEET, FEET[:1], ()])
def test_the_ellipsoid_does_not_depend_on_the_base_position(talos, weighting, contacts):
    robot, q = talos
    analyzer = ManipulabilityAnalyzer(robot, contacts, weighting)
    v = 0.3 * np.random.default_rng(15).normal(size=robot.nv)
    at_origin = q.copy()
    at_origin[:3] = 0.0
    reference = analyzer.compute(at_origin, v)
    for position in ((1e6, -2e6, 3.0), (1e9, 1e9, -1e9), (1e160, -1e160, 1e160), (0.3, -0.2, 1.05)):
        moved = q.copy()
        moved[:3] = position
        e = analyzer.compute(moved, v)
        for name in ("matrix", "center", "radii", "axes", "Jtau"):
            np.testing.assert_array_equal(getattr(e, name), getattr(reference, name), err_msg=f"{name} at {position}")
        assert e.horizontal_area == reference.horizontal_area and e.volume == reference.volume
        np.testing.assert_allclose(e.com, reference.com + np.array(position), rtol=1e-15, atol=1e-15)
        np.testing.assert_array_equal(e.q[:3], position)  # the result keeps the q it was given
    assert np.isfinite(reference.horizontal_area)


# ---------------------------------------------------------------------------- item 13
@pytest.mark.parametrize("tolerance", [math.nan, math.inf, -math.inf, 1.0, 1.5, 0.0, -1e-9, "1e-9", True, None])
def test_rank_tolerance_is_validated(talos, tolerance):
    robot, _ = talos
    with pytest.raises(ContactError, match="rank_tolerance"):
        ManipulabilityAnalyzer(robot, FEET, rank_tolerance=tolerance)


def test_a_valid_rank_tolerance_keeps_the_contacts(talos):
    robot, q = talos
    e = ManipulabilityAnalyzer(robot, FEET, rank_tolerance=1e-6).compute(q)
    assert e.constraint_rank == 12


# ---------------------------------------------------------------------------- item 14
@pytest.mark.parametrize("bad, what", [
    (lambda q: q.astype(complex) + 1j, "complex"),
    (lambda q: ["a"] * q.size, "strings"),
    (lambda q: [object()] * q.size, "objects"),
    (lambda q: [None] * q.size, "objects"),
    (lambda q: [q.tolist(), [1.0]], "inhomogeneous"),  # ragged
    (lambda q: np.ones(q.size, dtype=bool), "booleans"),
    (lambda q: [1.0, "2"] + [0.0] * (q.size - 2), "strings"),
])
def test_q_and_v_must_be_real_numbers(talos, bad, what):
    robot, q = talos
    analyzer = ManipulabilityAnalyzer(robot, FEET)
    with pytest.raises(ConfigurationError, match=f"q must be an array of real numbers.*{what}"):
        analyzer.compute(bad(q))
    v = np.zeros(robot.nv)
    with pytest.raises(ConfigurationError, match=f"v must be an array of real numbers.*{what}"):
        analyzer.compute(q, bad(v))
    with pytest.raises(ConfigurationError, match="q must be an array of real numbers"):
        analyzer.compute(None)


def test_q_as_a_list_or_float32_still_works(talos):
    robot, q = talos
    analyzer = ManipulabilityAnalyzer(robot, FEET)
    expected = analyzer.compute(q).horizontal_area
    assert analyzer.compute(q.tolist()).horizontal_area == expected
    assert analyzer.compute(q.astype(np.float32)).horizontal_area == pytest.approx(expected, rel=1e-4)


def test_non_numeric_effort_limits_and_weights(talos):
    robot, _ = talos
    with pytest.raises(ModelError, match="effort limit of joint 'leg_left_1_joint' must be a real number"):
        RobotModel.from_urdf(PRESETS["talos"].urdf_path(), effort_limits={"leg_left_1_joint": "a lot"})
    with pytest.raises(ModelError, match="effort_limits must be a mapping"):
        RobotModel.from_urdf(PRESETS["talos"].urdf_path(), effort_limits=[1.0, 2.0])
    with pytest.raises(ModelError, match="must be a real number"):
        robot.set_effort_limits({"leg_left_1_joint": 1 + 2j})
    k = robot.num_actuated
    for weights in ("heavy", np.ones(k) * (1 + 1j), ["1"] * k, {n: "1" for n in robot.actuated_names}):
        with pytest.raises(WeightingError, match="weights must be an array of real numbers"):
            ManipulabilityAnalyzer(robot, FEET, Weighting("diagonal", weights=weights))
    with pytest.raises(WeightingError, match="unknown or passive joints: 3"):
        ManipulabilityAnalyzer(robot, FEET, Weighting("diagonal", weights={3: 1.0}))
    for wq in ("identity", 1 + 1j, [None] * robot.nv):
        with pytest.raises(WeightingError, match=r"joint_weights \(Wq\) must be an array of real numbers"):
            ManipulabilityAnalyzer(robot, FEET, Weighting("joint_accelerations", joint_weights=wq))
    with pytest.raises(WeightingError, match="unknown weighting"):
        Weighting(name=5)


def test_one_name_where_a_list_of_names_is_expected(talos):
    """One name alone is a list of one, not its characters."""
    robot, q = talos
    path = PRESETS["talos"].urdf_path()
    one = RobotModel.from_urdf(path, passive_joints="arm_left_1_joint")
    assert one.passive_joints == ("arm_left_1_joint",) and one.num_actuated == robot.num_actuated - 1
    analyzer = ManipulabilityAnalyzer(robot, "left_sole_link")
    assert analyzer.contacts == (Contact("left_sole_link", "point"),)
    single = ManipulabilityAnalyzer(robot, FEET[0]).compute(q)
    assert single.horizontal_area == ManipulabilityAnalyzer(robot, [FEET[0]]).compute(q).horizontal_area
    assert analyzer.compute(q, contacts="right_sole_link").contacts == (Contact("right_sole_link"),)
    analyzer.contacts = [["left_sole_link", "surface"]]  # a list of (frame, kind) pairs that are lists
    assert analyzer.contacts == (FEET[0],)
    for bad in (None, 5, {"left_sole_link": "surface"}, b"left_sole_link"):
        with pytest.raises(ContactError, match="contacts must be a Contact, a frame name or a list of them"):
            ManipulabilityAnalyzer(robot, bad)
    with pytest.raises(ContactError, match=r"goes in a list: \[\(frame, 'surface'\)\]"):
        ManipulabilityAnalyzer(robot, ("left_sole_link", "surface"))
    with pytest.raises(ModelError, match="passive_joints must be a name or a list of names"):
        RobotModel.from_urdf(path, passive_joints=5)
    with pytest.raises(ModelError, match="passive_joints must be names"):
        RobotModel.from_urdf(path, passive_joints=[1, 2])


def test_other_bad_arguments_are_named(talos):
    robot, _ = talos
    path = PRESETS["talos"].urdf_path()
    with pytest.raises(ModelError, match="floating_base must be True or False, got 'no'"):
        RobotModel.from_urdf(path, floating_base="no")
    with pytest.raises(ModelError, match="gravity must be an array of real numbers"):
        RobotModel.from_urdf(path, gravity="down")
    with pytest.raises(ModelError, match="robot must be a RobotModel"):
        ManipulabilityAnalyzer("talos")
    with pytest.raises(ContactError, match="kind must be one of"):
        Contact("left_sole_link", ["surface"])
    with pytest.raises(UnknownJointError):
        robot.joint(["leg_left_1_joint"])
    with pytest.raises(UnknownFrameError):
        robot.frame_id(3)
    assert robot.has_frame(3) is False
    with pytest.raises(ModelError, match="URDF source must be a path or an XML string, not int"):
        RobotModel.from_urdf(3)
    from comanip_ros.core.robots import preset

    with pytest.raises(ModelError, match="unknown robot preset"):
        preset(["talos"])


# ---------------------------------------------------------------------------- item 4
def _latin1_urdf(urdf: str) -> bytes:
    body = urdf.split("?>", 1)[1]
    text = '<?xml version="1.0" encoding="ISO-8859-1"?>\n<!-- Gr\u00fc\u00dfe: r\u00e9glages de Ma\u00eftre -->' + body
    return text.encode("iso-8859-1")


def test_urdf_in_any_xml_encoding_loads(talos, talos_urdf, tmp_path):
    robot, q = talos
    expected = ManipulabilityAnalyzer(robot, FEET).compute(q).horizontal_area
    files = {"latin1.urdf": _latin1_urdf(talos_urdf), "bom.urdf": b"\xef\xbb\xbf" + talos_urdf.encode(),
             "utf16.urdf": talos_urdf.replace('<?xml version="1.0" ?>', '<?xml version="1.0" encoding="UTF-16"?>')
             .encode("utf-16")}
    for name, data in files.items():
        path = tmp_path / name
        path.write_bytes(data)
        for source in (path, str(path), data):
            model = RobotModel.from_urdf(source)
            assert model.nq == robot.nq and model.name == robot.name, name
            assert ManipulabilityAnalyzer(model, FEET).compute(q).horizontal_area == expected
    # The text with its BOM, as a string read by someone else, is XML too (not a file name).
    assert RobotModel.from_urdf("\ufeff" + talos_urdf).nq == robot.nq


def test_files_that_are_not_urdf_text_are_named(talos_urdf, tmp_path):
    binary = tmp_path / "model.bin"
    binary.write_bytes(bytes(range(256)) * 10)
    latin_undeclared = tmp_path / "undeclared.urdf"
    latin_undeclared.write_bytes(_latin1_urdf(talos_urdf).replace(b' encoding="ISO-8859-1"', b""))
    yaml_file = tmp_path / "talos.yaml"
    yaml_file.write_text("/**:\n  ros__parameters:\n    urdf_path: talos.urdf\n")
    for path, match in ((binary, "is binary data, not a URDF"), (latin_undeclared, r"is not utf-8 text \(byte \d+"),
                        (yaml_file, r"is not XML \(it starts with '/\*\*:")):
        with pytest.raises(ModelError, match=match) as error:
            RobotModel.from_urdf(path)
        assert f"URDF file '{path}'" in str(error.value) and "\n" not in str(error.value)
    # A long text that is not XML is not quoted whole as a "file name".
    with pytest.raises(ModelError, match="neither XML .* nor a file name") as error:
        RobotModel.from_urdf("robot: talos\n" * 10000)
    assert len(str(error.value)) < 200


# ---------------------------------------------------------------------------- item 21
def test_urdfdom_errors_become_one_line_naming_the_position(talos_urdf, tmp_path, capfd):
    broken = talos_urdf.replace('<child link="torso_2_link"/>', '<child link="no_such_link"/>', 1)
    assert broken != talos_urdf
    line = broken[:broken.index('name="torso_2_joint"')].count("\n") + 1
    path = tmp_path / "broken.urdf"
    path.write_text(broken)
    for source, name in ((path, f"URDF file '{path}'"), (broken, "URDF")):
        with pytest.raises(ModelError) as error:
            RobotModel.from_urdf(source)
        message = str(error.value)
        assert message.startswith(f"{name} line {line}: ") and "\n" not in message
        assert "child link [no_such_link] of joint [torso_2_joint] not found" in message
    assert "Error" not in capfd.readouterr().err  # urdfdom's own lines are in the message, not on stderr


def test_every_error_class_is_a_comanip_error():
    from comanip_ros.exceptions import BagError, OutputError

    for cls in (ModelError, ConfigurationError, ContactError, WeightingError, BagError, OutputError):
        assert issubclass(cls, ComanipError)


def test_in_frame_and_contains_refuse_what_is_not_a_rotation_or_an_acceleration(robots):
    from comanip_ros.core.robots import PRESETS

    preset = PRESETS["go2"]
    e = ManipulabilityAnalyzer(robots["go2"], preset.contacts).compute(preset.standing_configuration(robots["go2"]))
    for bad in (np.eye(3) * (1 + 1j), np.eye(2), np.full((3, 3), np.nan), 2 * np.eye(3), np.diag([1.0, 1.0, -1.0]),
                "identity"):
        with pytest.raises(ConfigurationError, match="rotation"):
            e.in_frame(bad)
    for bad in ([1.0, 2.0], [1j, 0, 0], [np.nan, 0, 0], "up"):
        with pytest.raises(ConfigurationError, match="cddot"):
            e.contains(bad)
    assert e.contains(e.center) and e.in_frame(np.eye(3)).radii.tolist() == e.radii.tolist()
