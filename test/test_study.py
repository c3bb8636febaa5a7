"""Design studies (comanip_ros.study, issue 13): every case against a direct evaluation of the same
state, the shipped examples end to end (CLI, CSV, figure, summary), physical properties of the swept
parameters on the paper's chains and real robots, the ground check, joint limits, and every error."""

from __future__ import annotations

import csv
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from comanip_ros import ComanipError, ManipulabilityAnalyzer, RobotModel, Weighting
from comanip_ros.feasible.friction import FrictionSetSolver
from comanip_ros.core.model import read_urdf_text
from comanip_ros.core.planar import planar_chain, planar_chain_urdf
from comanip_ros.core.robots import PRESETS
from comanip_ros.feasible.wrench_cone import ContactFriction
from comanip_ros.feasible.zonotope import torque_zonotope
from comanip_ros.exceptions import ModelError
from comanip_ros.paper.figures import FIGURE_4_CONFIGURATIONS
from comanip_ros.study import (
    FRICTION_METRICS,
    METRICS,
    EmptySweepError,
    StudySpecError,
    StudyWarning,
    UnknownNameError,
    evaluate_study,
    run,
)
from comanip_ros.study.outputs import best_and_worst, csv_text, summary_text
from comanip_ros.study.spec import parse_spec
from comanip_ros.study.robot import StudyRobot, scale_link_inertias, urdf_link_inertias
from comanip_ros.study.spec import RobotSpec, StudyRobotError

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
EXAMPLE_FILES = sorted(EXAMPLES.glob("*.yaml"))
RTOL = 1e-10

TALOS_KNEE = {"leg_left_4_joint": 1.0, "leg_right_4_joint": 1.0, "leg_left_3_joint": -0.5,
              "leg_right_3_joint": -0.5, "leg_left_5_joint": -0.5, "leg_right_5_joint": -0.5}


# ---------------------------------------------------------------------------------------------- oracles
def direct_metrics(robot: RobotModel, q: np.ndarray, contacts, weighting) -> dict:
    """The table's numbers from ManipulabilityAnalyzer.compute and e.feasible, written out here."""
    e = ManipulabilityAnalyzer(robot, contacts, weighting).compute(q)
    z = e.feasible
    out = {"r1": e.radii[0], "r2": e.radii[1], "r3": e.radii[2], "horizontal_area": e.horizontal_area,
           "volume": e.volume, "center_x": e.center[0], "center_y": e.center[1], "center_z": e.center[2],
           "com_x": e.com[0], "com_y": e.com[1], "com_z": e.com[2],
           "torque_horizontal_area": z.horizontal.area,
           "torque_guaranteed_acceleration": z.horizontal.guaranteed_acceleration,
           "torque_level_cut_area": z.level_cut.area,
           "torque_level_cut_guaranteed_acceleration": z.level_cut.guaranteed_acceleration,
           "torque_volume": z.volume, "s_in": z.s_in, "s_out": z.s_out}
    for i in range(3):
        for j, c in enumerate("xyz"):
            out[f"axis{i + 1}_{c}"] = e.axes[j, i]
    return out


def scaled_urdf(xml: str, scales: dict) -> str:
    """The URDF text with each named link's <mass> and <inertia> multiplied by its scale."""
    root = ET.fromstring(xml)
    for link in root.findall("link"):
        if link.get("name") not in scales:
            continue
        scale = float(scales[link.get("name")])  # (a numpy scalar's repr is not a number in numpy 2)
        inertial = link.find("inertial")
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * scale))
        inertia = inertial.find("inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia.get(key) is not None:
                inertia.set(key, repr(float(inertia.get(key)) * scale))
    return ET.tostring(root, encoding="unicode")


def independent_robot(result, case) -> RobotModel:
    """The case's robot built without the study: the preset or chain, links scaled in the URDF text,
    effort limits overridden."""
    spec = result.spec.robot
    if spec.preset:
        p = PRESETS[spec.preset]
        xml, floating, passive = read_urdf_text(p.urdf_path()), p.floating_base, ()
        efforts = dict(p.effort_limits)
    else:
        xml, floating, passive, efforts = planar_chain_urdf(spec.planar), False, ("joint1",), {}
    efforts.update(spec.effort_limits)
    if case.mass_scales:
        xml = scaled_urdf(xml, case.mass_scales)
    robot = RobotModel.from_urdf(xml, floating_base=floating, passive_joints=passive, effort_limits=efforts,
                                 gravity=spec.gravity if spec.planar is None else (spec.gravity or (0.0, 0.0, 0.0)))
    base = dict(zip(robot.actuated_names, robot.effort_limits.tolist()))
    if case.torque_scales:
        robot.set_effort_limits({**efforts, **{j: base[j] * s for j, s in case.torque_scales.items()}})
    return robot


def independent_q(result, robot: RobotModel, case) -> np.ndarray:
    """Standing, the case's joint values set, the lowest contact frame put at z = 0."""
    spec = result.spec.robot
    q = PRESETS[spec.preset].standing_configuration(robot) if spec.preset else robot.neutral()
    for name, value in case.joints.items():
        q[robot.joint(name).idx_q] = value
    if robot.floating_base and case.contacts:
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        q[2] -= min(data.oMf[robot.frame_id(c.frame)].translation[2] for c in case.contacts)
    return q


def assert_row(row, expected: dict, rtol: float = RTOL, atol: float = 1e-9) -> None:
    for name, value in expected.items():
        assert row[name] == pytest.approx(value, rel=rtol, abs=atol), name


# ---------------------------------------------------------------------------------------------- the CLI
@pytest.fixture
def comanip():
    """``comanip`` as a function of its arguments (comanip_ros.cli.main.main, which has ``study``)."""
    from comanip_ros.cli import main as cli

    return cli.main


def write_spec(tmp_path: Path, spec: dict, name: str = "study.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec))
    return path


# ---------------------------------------------------------------------------------------------- examples
@pytest.fixture(scope="module")
def example_results():
    return {path.stem: evaluate_study(path) for path in EXAMPLE_FILES}


def test_the_issue_examples_are_shipped():
    names = {p.stem for p in EXAMPLE_FILES}
    assert {"talos_knee_bend", "go2_stance_width", "g1_torque_halved", "paper_fig4"} <= names


@pytest.mark.parametrize("name", [p.stem for p in EXAMPLE_FILES])
def test_every_case_equals_a_direct_evaluation(example_results, name):
    result = example_results[name]
    assert len(result.table) == len(result.cases) == result.spec.case_count > 0
    for case, row in zip(result.cases, result.table):
        robot = independent_robot(result, case)
        q = independent_q(result, robot, case)
        np.testing.assert_allclose(row["q"], q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(case.q, q, rtol=0, atol=1e-12)
        assert row["contacts"] == "|".join(c.frame for c in case.contacts)
        assert_row(row, direct_metrics(robot, q, case.contacts, result.spec.weighting))
        if result.spec.friction is not None:
            frictions = result.spec.friction.for_contacts(case.contacts)
            f = FrictionSetSolver(robot, case.contacts, frictions).compute(q)
            assert row["friction_horizontal_area"] == pytest.approx(f.horizontal.area, rel=1e-6)
            assert row["friction_guaranteed_acceleration"] == pytest.approx(f.horizontal.guaranteed_acceleration,
                                                                            rel=1e-6)
            assert bool(row["friction_empty"]) == f.empty


def test_talos_knee_bend_cases_are_the_files_joint_group(example_results):
    result = example_results["talos_knee_bend"]
    knees = np.linspace(0.0, 2.4, 13)
    np.testing.assert_allclose(result.table["knee"], knees, atol=1e-12)
    for case, k in zip(result.cases, knees):
        assert case.joints == pytest.approx({name: c * k for name, c in TALOS_KNEE.items()}, abs=1e-12)
        # The soles stay level and on the ground all the way down: hip + knee + ankle pitch = 0.
        assert case.off_ground == () and case.lift < 1e-9 and case.tilt < 1e-9
    # The squat lowers the CoM.
    assert np.all(np.diff(result.table["com_z"]) < 0)
    # The straight-leg case has arms, torso and head of the SRDF half-sitting posture.
    robot = result.robot.base
    standing = PRESETS["talos"].standing_configuration(robot)
    arm = robot.joint("arm_left_4_joint").idx_q
    assert result.cases[0].q[arm] == standing[arm] != 0.0


def test_go2_stance_width_is_symmetric_and_on_the_ground(example_results):
    result = example_results["go2_stance_width"]
    t = result.table
    assert not any(t["off_ground"])
    # Left legs +w, right legs -w: the robot stays mirror-symmetric, its CoM in the sagittal plane.
    np.testing.assert_allclose(t["com_y"], 0.0, atol=1e-3)
    case = result.cases[-1]
    assert case.joints["FL_hip_joint"] == -case.joints["FR_hip_joint"] == pytest.approx(0.5)
    # Wider feet: a wider horizontal ellipse and torque set (the sideways reach grows).
    assert t["horizontal_area"][-1] > t["horizontal_area"][0]
    assert t["torque_horizontal_area"][-1] > t["torque_horizontal_area"][0]


def test_g1_every_torque_limit_halved_halves_radii_and_quarters_areas(example_results):
    """A real robot: the torque box halved halves Jtau's generators, so the radii and the torque set
    scale by 1/2 and every area by 1/4, while the friction set (its contact rows stay) does not."""
    t = example_results["g1_torque_halved"].table
    full = t[(t["legs"] == 1.0) & (t["upper_body"] == 1.0)][0]
    half = t[(t["legs"] == 0.5) & (t["upper_body"] == 0.5)][0]
    for name in ("r1", "r2", "r3"):
        assert half[name] == pytest.approx(0.5 * full[name], rel=1e-9)
    for name in ("horizontal_area", "torque_horizontal_area"):
        assert half[name] == pytest.approx(0.25 * full[name], rel=1e-9)
    # The level cut cddot_z = 0 is a section off the set's centre (gravity, cddot_vg_z < 0): halved about
    # the centre, the plane cuts relatively farther out, and a centrally symmetric set's sections shrink
    # away from its centre (Brunn-Minkowski): less than a quarter.
    assert full["center_z"] < -0.1
    assert half["torque_level_cut_area"] < 0.25 * full["torque_level_cut_area"]
    assert half["volume"] == pytest.approx(0.125 * full["volume"], rel=1e-9)
    assert half["s_in"] == pytest.approx(full["s_in"], rel=1e-9)
    assert half["s_out"] == pytest.approx(full["s_out"], rel=1e-9)
    assert half["friction_horizontal_area"] < full["friction_horizontal_area"]
    assert half["friction_horizontal_area"] != pytest.approx(0.25 * full["friction_horizontal_area"], rel=1e-3)
    # The friction set of G1's soles as the file gives them, computed here.
    result = example_results["g1_torque_halved"]
    case = result.cases[int(full["case"])]
    sole = ContactFriction(mu=0.7, half_length=0.085, half_width=0.03, sole_offset=(0.035, 0.0, -0.035))
    f = FrictionSetSolver(PRESETS["g1"].load(), case.contacts, sole).compute(case.q)
    assert full["friction_horizontal_area"] == pytest.approx(f.horizontal.area, rel=1e-6)
    # Weaker legs never help: every metric is monotone along each axis.
    grid = t["torque_horizontal_area"].reshape(6, 6)
    assert np.all(np.diff(grid, axis=0) < 0) and np.all(np.diff(grid, axis=1) < 0)


def test_paper_fig4_matches_the_papers_figure_module(example_results):
    result = example_results["paper_fig4"]
    robot = planar_chain(5)
    for q, row in zip(FIGURE_4_CONFIGURATIONS, result.table):
        np.testing.assert_allclose(row["q"], q, atol=0)
        ew = ManipulabilityAnalyzer(robot, (), Weighting("joint_accelerations", joint_weights=1.0)).compute(q)
        assert row["horizontal_area"] == pytest.approx(ew.horizontal_area, rel=RTOL)
        e = ManipulabilityAnalyzer(robot, (), "torque_limits").compute(q)
        polygon = torque_zonotope(e.Jtau[:2], np.ones(4), e.center[:2])
        assert row["torque_horizontal_area"] == pytest.approx(polygon.area, rel=RTOL)
        assert row["torque_guaranteed_acceleration"] == pytest.approx(polygon.guaranteed_acceleration, rel=RTOL)


def test_examples_run_from_the_command_line(comanip, tmp_path, capsys):
    for path in EXAMPLE_FILES:
        out = tmp_path / path.stem
        assert comanip(["study", str(path), "--out", str(out)]) == 0
        printed = capsys.readouterr().out
        assert "best (highest)" in printed and str(out.resolve()) in printed
        figure = out / "study.png"
        assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 20_000
        spec = yaml.safe_load(path.read_text())
        rows = list(csv.DictReader((out / "study.csv").open()))
        cases = math.prod(len(a.get("values", [])) or a.get("steps", 0) for a in spec.get("sweep", [])) \
            if "sweep" in spec else len(spec["postures"])
        assert len(rows) == cases
        assert (out / "summary.txt").read_text().strip() == printed.split("\n\nresults in")[0].strip()


def test_csv_holds_the_table(example_results):
    result = example_results["go2_payload"]
    rows = list(csv.reader(csv_text(result).splitlines()))
    header, body = rows[0], rows[1:]
    names = [n for n in result.table.dtype.names if n != "q"]
    assert header == names
    assert len(body) == len(result.table)
    for row, record in zip(body, result.table):
        for name, text in zip(header, row):
            value = record[name]
            if result.table.dtype[name].kind == "f":
                assert float(text) == pytest.approx(float(value), rel=1e-8, abs=1e-300)
            elif result.table.dtype[name].kind == "b":
                assert text == ("true" if value else "false")
            else:
                assert text == str(value)


def test_summary_names_the_best_and_worst_case_of_each_metric(example_results):
    result = example_results["talos_knee_bend"]
    text = summary_text(result)
    t = result.table
    for metric in METRICS + FRICTION_METRICS:
        if not metric.ranked:
            continue
        best, worst = best_and_worst(result, metric.name)
        assert t[metric.name][best[0]] == t[metric.name].max()
        assert t[metric.name][worst[0]] == t[metric.name].min()
        line = next(row for row in text.splitlines() if row.startswith(metric.name + " "))
        best_label, worst_label = f"({result.cases[best[0]].label})", f"({result.cases[worst[0]].label})"
        assert line.endswith(worst_label)
        assert best_label in line[:-len(worst_label)]


def test_run_returns_the_table_from_a_file_or_a_dict(example_results):
    path = EXAMPLES / "go2_payload.yaml"
    from_file = run(path)
    from_dict = run(yaml.safe_load(path.read_text()))
    assert from_file.dtype == from_dict.dtype
    for name in from_file.dtype.names:
        np.testing.assert_array_equal(from_file[name], from_dict[name])
    assert from_file["base_mass"].tolist() == pytest.approx([1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5])


# ---------------------------------------------------------------------------------------------- properties
@pytest.mark.parametrize("links", [4, 5, 7, 10])
def test_planar_torque_scale_scales_radii_zonotope_and_areas(links, rng):
    """The paper's chains: every torque limit times s scales every radius, the torque polygon (its
    vertices about the centre) and the guaranteed acceleration by s, areas by s^2."""
    robot = planar_chain(links)
    postures = {f"p{i}": {f"joint{j + 1}": float(x) for j, x in enumerate(robot.random_configuration(rng, 1.5))}
                for i in range(3)}
    scales = sorted(rng.uniform(0.2, 3.0, 3).round(6).tolist())
    contacts = {"free": [], "end_fixed": ["tip"]}
    result = evaluate_study({"robot": {"planar": links}, "postures": postures,
                             "sweep": [{"torque_scale": "all", "values": [1.0] + scales}]})
    fixed = evaluate_study({"robot": {"planar": links, "contacts": contacts["end_fixed"]}, "postures": postures,
                            "sweep": [{"torque_scale": "all", "values": [1.0] + scales}]})
    for res in (result, fixed):
        t = res.table
        for posture in postures:
            rows = t[t["posture"] == posture]
            ones = rows[rows["torque_scale"] == 1.0][0]
            geo_one = res.geometry[int(ones["case"])]
            for row in rows[rows["torque_scale"] != 1.0]:
                s = row["torque_scale"]
                np.testing.assert_allclose([row["r1"], row["r2"]], s * np.array([ones["r1"], ones["r2"]]), rtol=1e-9)
                for name in ("horizontal_area", "torque_horizontal_area"):
                    assert row[name] == pytest.approx(s * s * ones[name], rel=1e-9)
                assert row["torque_guaranteed_acceleration"] == pytest.approx(
                    s * ones["torque_guaranteed_acceleration"], rel=1e-9)
                geo = res.geometry[int(row["case"])]
                np.testing.assert_allclose(geo.zonotope - geo.center, s * (geo_one.zonotope - geo_one.center),
                                           atol=1e-12)
                assert row["s_in"] == pytest.approx(ones["s_in"], rel=1e-9)
                assert row["s_out"] == pytest.approx(ones["s_out"], rel=1e-9)


def test_planar_link_mass_scale_equals_a_rebuilt_scaled_urdf(rng):
    """A link mass scale on a chain gives the ellipse and polygon of the model rebuilt from the URDF
    with that link's mass and inertia scaled (and differs from the unscaled one)."""
    links = 5
    q = planar_chain(links).random_configuration(rng, 1.5)
    posture = {f"joint{j + 1}": float(x) for j, x in enumerate(q)}
    for contacts in ([], ["tip"]):
        result = evaluate_study({"robot": {"planar": links, "contacts": contacts}, "postures": {"p": posture},
                                 "sweep": [{"mass_scale": ["link2", "link4"], "values": [1.0, 0.5, 3.0]}]})
        for case, row in zip(result.cases, result.table):
            s = row["mass_scale"]
            xml = scaled_urdf(planar_chain_urdf(links), {"link2": s, "link4": s})
            rebuilt = RobotModel.from_urdf(xml, floating_base=False, passive_joints=("joint1",), gravity=(0, 0, 0))
            np.testing.assert_allclose(row["q"], q, atol=0)
            expected = direct_metrics(rebuilt, q, tuple(case.contacts), "torque_limits")
            assert_row(row, expected, rtol=1e-9)
        t = result.table
        assert t["horizontal_area"][1] != pytest.approx(t["horizontal_area"][0], rel=1e-3)


def test_every_link_heavier_by_s_shrinks_a_real_robot_by_s():
    """Go2: every link's mass and inertia times s is M times s: Jtau = J P M^-1 B over s, so radii
    and the torque set shrink by s and areas by s^2; the zero-torque acceleration stays."""
    links = [link for link, Y in urdf_link_inertias(read_urdf_text(PRESETS["go2"].urdf_path())).items() if Y.mass > 0]
    result = evaluate_study({"robot": "go2", "sweep": [{"mass_scale": links, "values": [1.0, 2.0, 4.0]}]})
    t = result.table
    one = result.geometry[0]
    for row, geo in zip(t[1:], result.geometry[1:]):
        s = row["mass_scale"]
        for name in ("r1", "r2", "r3"):
            assert row[name] == pytest.approx(t[name][0] / s, rel=1e-9), name
        for name in ("horizontal_area", "torque_horizontal_area"):
            assert row[name] == pytest.approx(t[name][0] / s ** 2, rel=1e-9), name
        np.testing.assert_allclose([row["center_x"], row["center_y"], row["center_z"]],
                                   [t["center_x"][0], t["center_y"][0], t["center_z"][0]], atol=1e-9)
        # The torque set shrinks about its (unchanged) centre ...
        np.testing.assert_allclose(geo.zonotope - geo.center, (one.zonotope - one.center) / s, atol=1e-9)
    # ... so less of it is left around zero acceleration: the guaranteed accelerations drop faster than 1/s.
    guaranteed = t["torque_guaranteed_acceleration"]
    assert np.all(guaranteed[1:] < guaranteed[0] / t["mass_scale"][1:])
    assert np.all(np.diff(t["torque_level_cut_guaranteed_acceleration"]) < 0)
    # The variants were fresh models: the study's own model keeps the URDF's masses.
    fresh = PRESETS["go2"].load().model
    for j in range(fresh.njoints):
        np.testing.assert_array_equal(result.robot.base.model.inertias[j].toDynamicParameters(),
                                      fresh.inertias[j].toDynamicParameters())


def test_scale_link_inertias_equals_pinocchios_scaled_urdf_on_every_robot():
    """The in-model scaling, link by link, against Pinocchio's model of the scaled URDF (links fixed
    to their parents included: Talos's sole and gripper links, G1's)."""
    for name in ("talos", "go2", "g1"):
        p = PRESETS[name]
        xml = read_urdf_text(p.urdf_path())
        inertias = urdf_link_inertias(xml)
        scales = {link: 1.0 + 0.37 * (i % 5) for i, (link, Y) in enumerate(inertias.items()) if Y.mass > 0}
        robot = RobotModel.from_urdf(xml, floating_base=True)
        scale_link_inertias(robot, scales, inertias)
        reference = RobotModel.from_urdf(scaled_urdf(xml, scales), floating_base=True)
        for j in range(robot.model.njoints):
            np.testing.assert_allclose(robot.model.inertias[j].toDynamicParameters(),
                                       reference.model.inertias[j].toDynamicParameters(), rtol=1e-12, atol=1e-12)


def test_contact_sets_are_evaluated_with_their_contacts():
    result = evaluate_study({"robot": "talos", "sweep": [{"contacts": {
        "double": {"left_sole_link": "surface", "right_sole_link": "surface"},
        "left": {"left_sole_link": "surface"}, "left_point": ["left_sole_link"]}}]})
    robot = PRESETS["talos"].load()
    t = result.table
    assert list(t["contacts"]) == ["left_sole_link|right_sole_link", "left_sole_link", "left_sole_link"]
    for case, row in zip(result.cases, t):
        assert_row(row, direct_metrics(robot, case.q, case.contacts, "torque_limits"))
    # Single support shrinks the balance measure (the README's demo).
    assert t["horizontal_area"][1] < t["horizontal_area"][0]


# ---------------------------------------------------------------------------------------------- the ground
def test_a_sweep_that_lifts_a_foot_is_reported_per_case_not_refused(rng):
    """Talos bending its left knee alone: the left sole leaves the ground and tilts; each case says so,
    with the height the foot rose (checked by forward kinematics here), and the ranking leaves those
    cases out."""
    result = evaluate_study({"robot": "talos", "friction": True, "sweep": [
        {"joint": "leg_left_4_joint", "values": [0.859, 0.9, 1.2, 1.6]}]})
    robot = result.robot.base
    data = robot.model.createData()
    standing = PRESETS["talos"].standing_configuration(robot)
    t = result.table
    assert t["off_ground"][0] == ""  # the SRDF's own knee angle (0.859 rad, to 1e-3)
    for case, row in zip(result.cases[1:], t[1:]):
        assert "left_sole_link" in row["off_ground"]
        q = standing.copy()
        q[robot.joint("leg_left_4_joint").idx_q] = row["leg_left_4_joint"]
        pin.framesForwardKinematics(robot.model, data, q)
        left, right = (data.oMf[robot.frame_id(f)].translation[2] for f in ("left_sole_link", "right_sole_link"))
        assert row["lift"] == pytest.approx(abs(left - right), abs=2e-3)  # standing: both at one height (1e-3)
        assert row["tilt"] > 0.02
        assert_row(row, direct_metrics(robot, q, case.contacts, "torque_limits"))
    best, worst = best_and_worst(result, "horizontal_area")
    assert best == worst == [0]  # the only case on the ground
    text = summary_text(result)
    assert "contact off the ground (not ranked" in text
    assert "leg_left_4_joint=1.6: left_sole_link" in text


def test_ground_tolerance_decides_what_is_off_the_ground():
    spec = {"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "values": [0.87]}]}
    tight = run({**spec, "ground_tolerance": 1e-5, "tilt_tolerance": 1e-5})
    loose = run({**spec, "ground_tolerance": 0.1, "tilt_tolerance": 0.5})
    assert tight["off_ground"][0] == "left_sole_link" and loose["off_ground"][0] == ""
    assert tight["lift"][0] == loose["lift"][0] > 1e-5


# ---------------------------------------------------------------------------------------------- joint values
def test_out_of_limit_values_warn_and_are_evaluated_as_given():
    spec = {"robot": "go2", "sweep": [{"joint": "FL_hip_joint", "values": [0.5, 1.2, 1.4]}]}
    with pytest.warns(StudyWarning, match=r"joint 'FL_hip_joint': values 1.2 .. 1.4 rad beyond its limits "
                                          r"\[-1.047, 1.047\] in 2 cases.*clip"):
        result = evaluate_study(spec)
    t = result.table
    assert list(t["out_of_limits"]) == ["", "FL_hip_joint", "FL_hip_joint"]
    idx = result.robot.base.joint("FL_hip_joint").idx_q
    np.testing.assert_allclose(t["q"][:, idx], [0.5, 1.2, 1.4])
    assert "warning: joint 'FL_hip_joint'" in summary_text(result)


def test_out_of_limit_values_are_clipped_when_asked(comanip, tmp_path, capsys):
    spec = {"robot": "go2", "sweep": [{"joint": "FL_hip_joint", "values": [0.5, 1.2, 1.4]}]}
    upper = float(PRESETS["go2"].load().model.upperPositionLimit[PRESETS["go2"].load().joint("FL_hip_joint").idx_q])
    with pytest.warns(StudyWarning, match="clipped to the limit"):
        tables = [run({**spec, "clip": True}), run(spec, clip=True)]
    for clipped in tables:
        idx = PRESETS["go2"].load().joint("FL_hip_joint").idx_q
        np.testing.assert_allclose(clipped["q"][:, idx], [0.5, upper, upper])
        assert list(clipped["out_of_limits"]) == ["", "FL_hip_joint", "FL_hip_joint"]
        assert clipped["r1"][1] == clipped["r1"][2]
    path = write_spec(tmp_path, spec)
    assert comanip(["study", str(path), "--out", str(tmp_path / "out"), "--clip", "--no-figure"]) == 0
    assert "clipped to the limit" in capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "out" / "study.csv").open()))
    assert rows[1]["r1"] == rows[2]["r1"]
    assert not (tmp_path / "out" / "study.png").exists()


def test_degrees_are_radians_times_pi_over_180():
    rad = run({"robot": "talos", "sweep": [{"joints": TALOS_KNEE, "values": [0.5, 1.0]}]})
    deg = run({"robot": "talos", "angles": "deg",
               "sweep": [{"joints": TALOS_KNEE, "values": [0.5 * 180 / math.pi, 1.0 * 180 / math.pi]}]})
    np.testing.assert_allclose(deg["q"], rad["q"], atol=1e-14)
    np.testing.assert_allclose(deg["horizontal_area"], rad["horizontal_area"], rtol=1e-12)


def test_a_robot_spec_made_in_code_takes_the_urdf_default_floating_base(tmp_path):
    """RobotSpec(urdf=...) built in code leaves floating_base None: the URDF default (True), as a study
    file without the key gets; and a spec naming no robot is refused, saying so (issue 27: mypy found both)."""
    (tmp_path / "chain.urdf").write_text(planar_chain_urdf(2))
    robot = StudyRobot(RobotSpec(urdf=tmp_path / "chain.urdf")).base
    expected = RobotModel.from_urdf(planar_chain_urdf(2))  # from_urdf's own default: floating
    assert robot.floating_base and (robot.nq, robot.nv) == (expected.nq, expected.nv) == (9, 8)
    with pytest.raises(StudyRobotError, match="one of preset, urdf and planar"):
        StudyRobot(RobotSpec())


def test_a_urdf_robot_with_a_continuous_joint_and_standing_values(tmp_path):
    """A URDF given by a path relative to the study file, a continuous joint set as an angle (cos, sin)."""
    xml = planar_chain_urdf(3).replace('<joint name="joint3" type="revolute">', '<joint name="joint3" type="continuous">')
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "chain.urdf").write_text(xml)
    path = write_spec(tmp_path, {"robot": {"urdf": "robots/chain.urdf", "floating_base": False,
                                           "passive_joints": ["joint1"], "effort_limits": {"joint3": 2.0},
                                           "standing": {"joint1": 0.3}},
                                 "sweep": [{"joint": "joint3", "values": [0.0, 2.5, 3.5]}]})
    result = evaluate_study(path)
    robot = RobotModel.from_urdf(xml, floating_base=False, passive_joints=("joint1",), effort_limits={"joint3": 2.0})
    j3 = robot.joint("joint3")
    assert j3.continuous
    for case, row in zip(result.cases, result.table):
        q = robot.neutral()
        q[robot.joint("joint1").idx_q] = 0.3
        angle = row["joint3"]
        q[j3.idx_q:j3.idx_q + 2] = (math.cos(angle), math.sin(angle))
        np.testing.assert_allclose(row["q"], q, atol=1e-15)
        assert_row(row, direct_metrics(robot, q, (), "torque_limits"))
    assert not any(result.table["out_of_limits"])  # a continuous joint has no limits


# ---------------------------------------------------------------------------------------------- errors
TALOS_SWEEP = {"joint": "leg_left_4_joint", "values": [1.0]}

ERRORS = [
    ({"sweep": [TALOS_SWEEP]}, StudySpecError, "'robot' is missing"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_9_joint", "values": [1.0]}]}, UnknownNameError,
     "sweep[0].joints: unknown joint 'leg_left_9_joint'"),
    ({"robot": "talos", "postures": {"p": {"knee": 1.0}}}, UnknownNameError, "postures.p: unknown joint 'knee'"),
    ({"robot": {"preset": "talos", "standing": {"kne": 1.0}}, "sweep": [TALOS_SWEEP]}, UnknownNameError,
     "robot.standing: unknown joint 'kne'"),
    ({"robot": "talos", "sweep": [{"mass_scale": ["left_arm"], "values": [2.0]}]}, UnknownNameError,
     "sweep[0].mass_scale: unknown link 'left_arm'"),
    ({"robot": {"planar": 4}, "sweep": [{"mass_scale": ["tip"], "values": [2.0]}]}, UnknownNameError,
     "link 'tip' has no mass"),
    ({"robot": "talos", "sweep": [{"contacts": {"a": ["left_hand"]}}]}, UnknownNameError,
     "sweep[0].contacts.a: unknown frame 'left_hand'"),
    ({"robot": {"preset": "go2", "contacts": ["FL_toe"]}, "sweep": [TALOS_SWEEP]}, UnknownNameError,
     "robot.contacts: unknown frame 'FL_toe'"),
    ({"robot": {"planar": 4}, "sweep": [{"torque_scale": ["joint1"], "values": [2.0]}]}, UnknownNameError,
     "joint 'joint1' is passive"),
    ({"robot": "go2", "sweep": [{"torque_scale": ["FL_knee"], "values": [2.0]}]}, UnknownNameError,
     "sweep[0].torque_scale: unknown joint 'FL_knee'"),
    ({"robot": "go2", "friction": {"frames": {"FL_toe": {"mu": 0.5}}},
      "sweep": [{"joint": "FL_hip_joint", "values": [0.1]}]}, UnknownNameError, "friction.frames: 'FL_toe'"),
    ({"robot": {"preset": "go2", "effort_limits": {"FL_knee": 3.0}}, "sweep": [TALOS_SWEEP]}, UnknownNameError,
     "robot.effort_limits: unknown joint 'FL_knee'"),
    ({"robot": {"urdf": "x.urdf", "passive_joints": ["j9"]}, "sweep": [TALOS_SWEEP]}, ModelError, "x.urdf"),
    ({"robot": "robby", "sweep": [TALOS_SWEEP]}, ModelError, "unknown robot preset 'robby'"),
    ({"robot": "talos", "sweep": []}, EmptySweepError, "sweep: is empty"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "values": []}]}, EmptySweepError,
     "sweep[0].values: is empty"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": 0, "to": 1, "steps": 0}]}, EmptySweepError,
     "sweep[0].steps: is 0"),
    ({"robot": "talos", "postures": {}}, EmptySweepError, "postures: is empty"),
    ({"robot": "talos", "sweep": [{"contacts": {}}]}, EmptySweepError, "sweep[0].contacts: has no contact set"),
    ({"robot": "talos", "sweep": [{"torque_scale": [], "values": [1.0]}]}, EmptySweepError, "names no joint"),
    ({"robot": "talos", "sweep": [{"joints": {}, "values": [1.0]}]}, EmptySweepError, "names no joint"),
    ({"robot": "talos"}, StudySpecError, "nothing to compare"),
    ({"robot": "talos", "sweep": [{"torque_scale": "all", "values": [1.0, -0.5]}]}, StudySpecError,
     "sweep[0].values[1]: must be > 0"),
    ({"robot": "talos", "sweep": [{"mass_scale": ["base_link"], "values": [0]}]}, StudySpecError, "must be > 0"),
    ({"robot": "talos", "sweep": [{"torque_scale": "all", "values": [1.0, 1e-300]}]}, StudySpecError,
     "sweep[0].values[1]: a scale of 1e-300 is outside 1e-06 .. 1e+06"),
    ({"robot": "talos", "sweep": [{"mass_scale": ["base_link"], "from": 0.5, "to": 1e7, "steps": 3}]},
     StudySpecError, "sweep[0].to: a scale of 1e+07 is outside"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "values": [float("nan")]}]}, StudySpecError,
     "must be finite"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "values": ["deep"]}]}, StudySpecError,
     "sweep[0].values[0]: must be a number, got 'deep'"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "values": [True]}]}, StudySpecError,
     "must be a number, got True"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "values": [1.0, 1.0]}]}, StudySpecError,
     "given twice"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": 0, "to": 1, "steps": 2.5}]},
     StudySpecError, "steps: must be a whole number"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": 1, "to": 1, "steps": 3}]}, StudySpecError,
     "from and to are both 1"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": 0, "steps": 3}]}, StudySpecError,
     "to missing"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": 0, "to": 1, "steps": 3, "values": [1.0]}]},
     StudySpecError, "either values"),
    ({"robot": "talos", "sweeps": [TALOS_SWEEP]}, StudySpecError, "unknown key 'sweeps'"),
    ({"robot": "talos", "sweep": [{**TALOS_SWEEP, "step": 3}]}, StudySpecError, "sweep[0]: unknown key 'step'"),
    ({"robot": "talos", "sweep": [{**TALOS_SWEEP, "torque_scale": "all"}]}, StudySpecError, "exactly one of"),
    ({"robot": "talos", "sweep": [TALOS_SWEEP, {"torque_scale": "all", "values": [1.0]},
                                  {"mass_scale": ["base_link"], "values": [1.0]}]}, StudySpecError, "at most 2"),
    ({"robot": "talos", "postures": {"a": {}}, "sweep": [TALOS_SWEEP, {"torque_scale": "all", "values": [1.0]}]},
     StudySpecError, "at most 2"),
    ({"robot": "talos", "sweep": [{**TALOS_SWEEP, "name": "k"}, {"torque_scale": "all", "name": "k", "values": [1.0]}]},
     StudySpecError, "'k' names two axes"),
    ({"robot": "talos", "sweep": [{**TALOS_SWEEP, "name": "r1"}]}, StudySpecError, "'r1' is a column"),
    ({"robot": "talos", "postures": {"a": {"leg_left_4_joint": 1.0}}, "sweep": [TALOS_SWEEP]}, StudySpecError,
     "joint 'leg_left_4_joint' is set by postures too"),
    ({"robot": "talos", "angles": "grad", "sweep": [TALOS_SWEEP]}, StudySpecError, "angles: must be 'rad' or 'deg'"),
    ({"robot": "talos", "weighting": "fastest", "sweep": [TALOS_SWEEP]}, StudySpecError, "unknown weighting 'fastest'"),
    ({"robot": "talos", "friction": {"mu": -1}, "sweep": [TALOS_SWEEP]}, StudySpecError, "friction: mu must be"),
    ({"robot": "talos", "friction": {"muu": 1}, "sweep": [TALOS_SWEEP]}, StudySpecError, "friction: unknown key 'muu'"),
    ({"robot": {"preset": "talos", "urdf": "t.urdf"}, "sweep": [TALOS_SWEEP]}, StudySpecError, "exactly one of"),
    ({"robot": {"preset": "talos", "floating_base": False}, "sweep": [TALOS_SWEEP]}, StudySpecError,
     "robot.floating_base: is the preset's"),
    ({"robot": {"planar": 1}, "sweep": [TALOS_SWEEP]}, StudySpecError, "robot.planar: must be the number of links"),
    ({"robot": "talos", "ground_tolerance": 0, "sweep": [TALOS_SWEEP]}, StudySpecError, "ground_tolerance: must be > 0"),
    ({"robot": "talos", "clip": "yes", "sweep": [TALOS_SWEEP]}, StudySpecError, "clip: must be true or false"),
    ({"robot": "talos", "sweep": [{"contacts": {"a": {"left_sole_link": "flat"}}}]}, StudySpecError,
     "kind must be one of point, surface"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": 0, "to": 1, "steps": 101},
                                  {"joint": "leg_right_4_joint", "from": 0, "to": 1, "steps": 101}]},
     StudySpecError, "10201 cases: at most 10000"),
    ({"robot": "talos", "sweep": [{"joints": {"leg_left_4_joint": 1e300}, "values": [0.5]}]}, StudySpecError,
     "joints: joint 'leg_left_4_joint' would be set to 5e+299 (rad or m): beyond 1e+09"),
    # refused before a value is made: 10^12 steps once filled the memory (MemoryError, exit 3)
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": 0, "to": 1, "steps": 10 ** 12}]},
     StudySpecError, "steps: 1000000000000 values: a study has at most 10000 cases"),
    ({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "values": [1e-6 * k for k in range(200_000)]}]},
     StudySpecError, "values: 200000 values: a study has at most 10000 cases"),
]


@pytest.mark.parametrize("spec, error, message", ERRORS, ids=[e[2][:40] for e in ERRORS])
def test_errors_name_the_culprit_in_one_line(spec, error, message):
    with pytest.raises(error) as info:
        run(spec)
    text = str(info.value)
    assert isinstance(info.value, ComanipError)
    assert message in text
    assert "\n" not in text and len(text) < 700


def test_a_scale_range_keeps_its_smallest_value():
    """from 1e-6 to 1e6 in 2 steps: the round-off rule that writes 0 for -2.8e-17 must not make a scale
    of 1e-6 a 0 (which the bound on the given ends let through)."""
    spec = parse_spec({"robot": "talos", "sweep": [{"torque_scale": "all", "from": 1e-6, "to": 1e6, "steps": 2}]})
    assert spec.axes[0].values == (1e-6, 1e6)
    knees = parse_spec({"robot": "talos", "sweep": [{"joint": "leg_left_4_joint", "from": -0.3, "to": 0.3,
                                                     "steps": 3}]})
    assert knees.axes[0].values == (-0.3, 0.0, 0.3)


def test_the_study_file_is_named_in_its_errors(tmp_path):
    path = write_spec(tmp_path, {"robot": "talos", "sweep": [{"joint": "knee", "values": [1.0]}]})
    with pytest.raises(UnknownNameError, match=f"study '{path}': sweep"):
        run(path)
    path = write_spec(tmp_path, {"robot": {"preset": "go2", "effort_limits": {"knee": 3.0}},
                                 "sweep": [{"joint": "FL_hip_joint", "values": [0.1]}]}, "efforts.yaml")
    with pytest.raises(UnknownNameError, match=f"study '{path}': robot.effort_limits: unknown joint 'knee'"):
        run(path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: talos\nsweep:\n  - joint: [unclosed\n")
    with pytest.raises(StudySpecError, match=r"bad.yaml' line \d+ column \d+: not valid YAML"):
        run(bad)
    (tmp_path / "twice.yaml").write_text("robot: go2\nrobot: talos\nsweep: []\n")  # YAML keeps the last silently
    with pytest.raises(StudySpecError, match=r"twice.yaml' line 2 column 1: not valid YAML: the key 'robot' is given twice"):
        run(tmp_path / "twice.yaml")
    (tmp_path / "list.yaml").write_text("- robot: talos\n")
    with pytest.raises(StudySpecError, match="must hold a mapping"):
        run(tmp_path / "list.yaml")
    with pytest.raises(StudySpecError, match="cannot read study file"):
        run(tmp_path / "missing.yaml")


def test_the_command_line_reports_errors_in_one_line_with_code_2(comanip, tmp_path, capsys):
    path = write_spec(tmp_path, {"robot": "talos", "sweep": [{"joint": "knee", "values": [1.0]}]})
    assert comanip(["study", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comanip: error: ") and "unknown joint 'knee'" in err and err.count("\n") == 1
    good = EXAMPLES / "paper_fig4.yaml"
    (tmp_path / "file").write_text("")
    assert comanip(["study", str(good), "--out", str(tmp_path / "file")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert comanip(["study"]) == 2
    assert "comanip: error:" in capsys.readouterr().err


def test_the_default_output_folder_is_named_after_the_study(comanip, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert comanip(["study", str(EXAMPLES / "paper_fig4.yaml"), "--no-figure"]) == 0
    assert (tmp_path / "study_paper_fig4" / "study.csv").is_file()
    assert (tmp_path / "study_paper_fig4" / "summary.txt").read_text().startswith("study 'paper_fig4'")


def test_an_empty_friction_set_is_reported_with_its_most_violated_contact(comanip, tmp_path, capsys):
    """Feet asked to push 5 kN each: no torque in Go2's box does it, so the friction set is empty in
    every case (area 0, guaranteed -inf, the most violated contact named), in the table, the CSV, the
    summary and the figure."""
    spec = {"name": "go2_crushing", "robot": "go2", "friction": {"f_min": 5000.0},
            "sweep": [{"name": "width", "joints": {"FL_hip_joint": 1.0, "FR_hip_joint": -1.0}, "values": [0.0, 0.2]}]}
    result = evaluate_study(spec)
    t = result.table
    robot = PRESETS["go2"].load()
    for case, row in zip(result.cases, t):
        f = FrictionSetSolver(robot, case.contacts, ContactFriction(f_min=5000.0)).compute(case.q)
        assert f.empty and bool(row["friction_empty"])
        assert row["friction_most_violated"] == f.most_violated
        assert row["friction_most_violated"] in {c.frame for c in case.contacts}
        assert row["friction_horizontal_area"] == 0.0 and row["friction_guaranteed_acceleration"] == -math.inf
    assert "friction set empty (no torque in the box keeps every contact)" in summary_text(result)
    path = write_spec(tmp_path, spec)
    assert comanip(["study", str(path), "--out", str(tmp_path / "out")]) == 0
    capsys.readouterr()
    rows = list(csv.DictReader((tmp_path / "out" / "study.csv").open()))
    assert [r["friction_guaranteed_acceleration"] for r in rows] == ["-inf", "-inf"]
    assert [r["friction_empty"] for r in rows] == ["true", "true"]
    assert (tmp_path / "out" / "study.png").stat().st_size > 20_000


def test_s_in_and_s_out_rank_by_their_distance_to_one():
    """s_in and s_out are ratios of the ellipsoid's size to the exact set's: 4.5 (an ellipsoid far too
    small, paper_fig4's identity weighting) is the worst case, not the best; 1.1 beats 0.8."""
    from types import SimpleNamespace

    from comanip_ros.study.outputs import best_and_worst

    class Table(dict):  # columns by name, len() the rows, as the study's table
        def __len__(self) -> int:
            return len(self["off_ground"])

    table = Table(off_ground=[False] * 4, s_out=[0.8, 4.5, 1.1, math.nan], r1=[1.0, 3.0, 2.0, 0.5])
    result = SimpleNamespace(table=table)
    assert best_and_worst(result, "s_out") == ([2], [1])
    assert best_and_worst(result, "r1") == ([1], [3])  # the others: highest is best
