"""Bad URDFs (``rabbit_pin.model.urdf``): each kind raises its own RabbitPinError subclass with a
message naming the file, the element and the value. Every bad file is an lxml edit of the real
``models/rabbit.urdf`` written into ``tmp_path`` (``tests/urdf_edits.py``), so these tests
follow the shipped model when it changes."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree
from urdf_edits import (
    Q_TABLE2_INITIAL,
    RABBIT_URDF,
    WEIGHT,
    _edited,
    _joint,
    _link,
    _set,
    _with_attrs,
    knee_axis_x,
    leg_without_foot,
    malformed_xml,
    mass_five,
    missing_file,
    root_not_robot,
)

import rabbit_pin
from rabbit_pin import errors


def _load_error(path: Path, error: type[errors.URDFError], *fragments: str) -> str:
    """Assert that loading ``path`` raises exactly ``error`` naming the path and each fragment."""
    with pytest.raises(error) as info:
        rabbit_pin.load_rabbit(path)
    assert type(info.value) is error, f"expected {error.__name__}, got {type(info.value).__name__}"
    assert info.value.path == str(path)
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in message: {message}"
    return message


@pytest.mark.parametrize(
    "error",
    [
        errors.InvalidArgumentError,
        errors.URDFError,
        errors.URDFNotFoundError,
        errors.URDFSyntaxError,
        errors.InvalidMassError,
        errors.InvalidInertiaError,
        errors.UnsupportedJointError,
        errors.JointAxisError,
        errors.JointLimitError,
        errors.LegStructureError,
        errors.SolutionFileError,
    ],
)
def test_error_is_a_rabbit_pin_error(error: type) -> None:
    assert issubclass(error, errors.RabbitPinError)
    assert getattr(rabbit_pin, error.__name__) is error


def test_original_urdf_loads() -> None:
    robot = rabbit_pin.load_rabbit(RABBIT_URDF)
    assert robot.total_mass == pytest.approx(40.0)


def test_missing_file(tmp_path: Path) -> None:
    path = missing_file(tmp_path)
    message = _load_error(path, errors.URDFNotFoundError, "no such file")
    assert issubclass(errors.URDFNotFoundError, FileNotFoundError), message


def test_malformed_xml(tmp_path: Path) -> None:
    message = _load_error(malformed_xml(tmp_path), errors.URDFSyntaxError, "link")
    assert re.search(r"line \d+", message), message


def test_root_element_not_robot(tmp_path: Path) -> None:
    _load_error(root_not_robot(tmp_path), errors.URDFSyntaxError, "<model>", "<robot>")


def test_mass_not_a_number(tmp_path: Path) -> None:
    path = mass_five(tmp_path)
    _load_error(path, errors.InvalidMassError, "'left_tibia'", "'five'")
    # Why the check exists: Pinocchio alone loads the file and gives the tibia a mass of 0.
    model = pin.buildModelFromUrdf(str(path))
    assert model.inertias[model.getJointId("left_knee")].mass == 0.0
    reference = pin.buildModelFromUrdf(str(RABBIT_URDF))
    assert reference.inertias[reference.getJointId("left_knee")].mass == pytest.approx(3.2)


@pytest.mark.parametrize("mass", ["0", "-3"])
def test_mass_not_positive(tmp_path: Path, mass: str) -> None:
    path = _with_attrs(tmp_path, "link", "left_tibia", "inertial/mass", value=mass)
    _load_error(path, errors.InvalidMassError, "'left_tibia'", repr(mass), "positive")


def test_moving_link_without_inertial(tmp_path: Path) -> None:
    def edit(doc: etree._ElementTree) -> None:
        tibia = _link(doc, "left_tibia")
        tibia.remove(tibia.find("inertial"))

    path = _edited(tmp_path, edit)
    _load_error(path, errors.InvalidMassError, "'left_tibia'", "'left_knee'", "<inertial>")


def test_inertia_not_a_number(tmp_path: Path) -> None:
    path = _with_attrs(tmp_path, "link", "left_femur", "inertial/inertia", ixx="abc")
    _load_error(path, errors.InvalidInertiaError, "'left_femur'", "ixx", "'abc'")


def test_inertia_not_positive_definite(tmp_path: Path) -> None:
    path = _with_attrs(tmp_path, "link", "left_femur", "inertial/inertia", iyy="-1")
    _load_error(path, errors.InvalidInertiaError, "'left_femur'", "iyy=-1", "positive definite")


def test_inertia_violates_triangle_inequality(tmp_path: Path) -> None:
    def edit(doc: etree._ElementTree) -> None:
        _set(_link(doc, "torso").find("inertial/inertia"), ixx="0.1", iyy="0.1", izz="5")

    path = _edited(tmp_path, edit)
    _load_error(path, errors.InvalidInertiaError, "'torso'", "izz=5", "triangle inequality")


@pytest.mark.parametrize("jtype", ["prismatic", "continuous"])
def test_unsupported_joint_type(tmp_path: Path, jtype: str) -> None:
    path = _with_attrs(tmp_path, "joint", "left_knee", None, type=jtype)
    _load_error(path, errors.UnsupportedJointError, "'left_knee'", repr(jtype), "revolute")


def test_joint_axis_off_plane(tmp_path: Path) -> None:
    _load_error(knee_axis_x(tmp_path), errors.JointAxisError, "'left_knee'", "(1, 0, 0)", "+y")


def test_joint_origin_rpy_tilts_axis_out_of_plane(tmp_path: Path) -> None:
    # axis +y in the joint frame, but a roll of 0.3 rad turns it to (0, cos 0.3, sin 0.3).
    path = _with_attrs(tmp_path, "joint", "right_knee", "origin", rpy="0.3 0 0")
    _load_error(path, errors.JointAxisError, "'right_knee'", "0.9553", "0.2955")


def test_joint_axis_error_names_the_urdf_values(tmp_path: Path) -> None:
    path = _with_attrs(tmp_path, "joint", "right_knee", "origin", rpy="0.3 0 0")
    message = _load_error(path, errors.JointAxisError, "'right_knee'", "0 1 0", "0.3 0 0")
    assert re.search(r"line \d+", message), message


def test_joint_axis_error_blames_the_tilted_joint(tmp_path: Path) -> None:
    def edit(doc: etree._ElementTree) -> None:
        hip, knee = _joint(doc, "left_hip"), _joint(doc, "left_knee")
        _set(hip.find("origin"), rpy="0.3 0 0")
        doc.getroot().remove(knee)
        hip.addprevious(knee)  # valid URDF: joint order in the file is free

    message = _load_error(_edited(tmp_path, edit), errors.JointAxisError, "'left_hip'")
    assert "left_knee" not in message, message


def test_minus_y_axis_is_accepted(tmp_path: Path) -> None:
    def edit(doc: etree._ElementTree) -> None:
        _set(_joint(doc, "left_knee").find("axis"), xyz="0 -1 0")
        _set(_joint(doc, "right_hip").find("axis"), xyz="0 -1 0")

    original = rabbit_pin.load_rabbit(RABBIT_URDF)
    flipped = rabbit_pin.load_rabbit(_edited(tmp_path, edit))
    assert flipped.legs["left"].knee_axis == -1.0
    assert flipped.legs["right"].hip_axis == -1.0
    assert flipped.legs["left"].hip_axis == 1.0
    zero = np.zeros(5)
    for stance in ("left", "right"):
        ref = original.inverse_dynamics(Q_TABLE2_INITIAL, zero, zero, stance)
        got = flipped.inverse_dynamics(Q_TABLE2_INITIAL, zero, zero, stance)
        np.testing.assert_allclose(got.grf, [0.0, WEIGHT], atol=1e-9)
        np.testing.assert_allclose(got.grf, ref.grf, atol=1e-9)
        # u and tau_v are in the paper's coordinates, which do not depend on the axis signs.
        np.testing.assert_allclose(got.u, ref.u, atol=1e-9)
        np.testing.assert_allclose(got.tau_v, ref.tau_v, atol=1e-9)


def test_joint_without_limit(tmp_path: Path) -> None:
    def edit(doc: etree._ElementTree) -> None:
        knee = _joint(doc, "right_knee")
        knee.remove(knee.find("limit"))

    _load_error(_edited(tmp_path, edit), errors.JointLimitError, "'right_knee'", "<limit>")


@pytest.mark.parametrize(("lower", "upper"), [("2.4", "0.0"), ("1.0", "1.0")])
def test_joint_limit_lower_not_below_upper(tmp_path: Path, lower: str, upper: str) -> None:
    path = _with_attrs(tmp_path, "joint", "left_knee", "limit", lower=lower, upper=upper)
    _load_error(path, errors.JointLimitError, "'left_knee'", f"lower={lower}", f"upper={upper}")


def test_leg_without_foot(tmp_path: Path) -> None:
    path = leg_without_foot(tmp_path)
    _load_error(path, errors.LegStructureError, "'left_knee'", "'left_tibia'", "foot")


def test_leg_with_three_joints(tmp_path: Path) -> None:
    def edit(doc: etree._ElementTree) -> None:
        # tibia -(revolute left_ankle)-> left_talus -(fixed left_foot_joint)-> left_foot
        root = doc.getroot()
        talus = etree.SubElement(root, "link", name="left_talus")
        talus.append(copy.deepcopy(_link(doc, "left_tibia").find("inertial")))
        ankle = copy.deepcopy(_joint(doc, "left_knee"))
        ankle.set("name", "left_ankle")
        ankle.find("parent").set("link", "left_tibia")
        ankle.find("child").set("link", "left_talus")
        root.append(ankle)
        foot_joint = _joint(doc, "left_foot_joint")
        foot_joint.find("parent").set("link", "left_talus")
        foot_joint.find("origin").set("xyz", "0 0 0")

    path = _edited(tmp_path, edit)
    _load_error(path, errors.LegStructureError, "'left_hip'", "left_ankle", "'left_knee'")


def test_three_legs(tmp_path: Path) -> None:
    def edit(doc: etree._ElementTree) -> None:
        root = doc.getroot()
        for element in list(root):
            if element.tag in ("link", "joint") and element.get("name").startswith("left_"):
                twin = copy.deepcopy(element)
                twin.set("name", twin.get("name").replace("left_", "middle_", 1))
                for end in twin.findall("parent") + twin.findall("child"):
                    end.set("link", end.get("link").replace("left_", "middle_", 1))
                root.append(twin)

    path = _edited(tmp_path, edit)
    _load_error(path, errors.LegStructureError, "'torso'", "3", "left_hip", "middle_hip")
