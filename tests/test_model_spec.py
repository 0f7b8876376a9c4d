"""Robot specs (``rabbit_pin.model.spec``): built-in Bolt, spec files and their errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import BOLT_SPEC
from lxml import etree

import rabbit_pin as rp
from rabbit_pin import errors
from rabbit_pin.model.spec import bolt_urdf_path


def test_bolt_is_found_through_the_installed_distribution():
    path = bolt_urdf_path()
    assert path.is_file() and path.name == "bolt.urdf"
    assert "example-robot-data" in str(path)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_spec_file_loads_bolt_from_its_urdf(tmp_path):
    spec = _write(tmp_path / "bolt.toml", f'urdf = "{bolt_urdf_path()}"\n' + BOLT_SPEC)
    robot = rp.load_biped(spec)
    assert robot.legs["right"].knee_joint == "FR_KFE"
    assert robot.limit_defaults == {"normal_force": 0.5}
    same = rp.load_biped(bolt_urdf_path(), spec=spec)  # --robot URDF --spec FILE
    assert same.model.nv == robot.model.nv == 7


def _spec_error(tmp_path, text, error, *fragments, source=None):
    spec = _write(tmp_path / "spec.toml", text)
    with pytest.raises(error) as info:
        rp.limits_for(rp.load_biped(source or "bolt", spec=spec))
    for f in fragments:
        assert f in str(info.value), str(info.value)
    return str(info.value)


def test_spec_missing_joint_lists_the_candidates(tmp_path):
    msg = _spec_error(
        tmp_path,
        BOLT_SPEC.replace('"FL_KFE"', '"FL_KNEE"'),
        errors.LegStructureError,
        "'FL_KNEE'",
        "left knee joint",
        "candidates",
        "FL_KFE",
    )
    assert str(bolt_urdf_path()) in msg


def test_spec_missing_foot_frame_lists_the_candidates(tmp_path):
    _spec_error(
        tmp_path,
        BOLT_SPEC.replace('"FR_FOOT"', '"FR_TOE"'),
        errors.LegStructureError,
        "'FR_TOE'",
        "candidates",
        "FR_FOOT",
    )


def test_spec_lock_unknown_joint_lists_the_candidates(tmp_path):
    _spec_error(
        tmp_path,
        BOLT_SPEC.replace("FL_HAA = 0.0", "FL_HAB = 0.0"),
        errors.LegStructureError,
        "'FL_HAB'",
        "candidates",
        "FL_HAA",
    )


def test_spec_lock_outside_the_joint_range(tmp_path):
    _spec_error(
        tmp_path,
        BOLT_SPEC.replace("FL_HAA = 0.0", "FL_HAA = 12.0"),
        errors.JointLimitError,
        "'FL_HAA'",
        "12.0",
        "[-10.0, 10.0]",
    )


def test_bolt_unlocked_abduction_is_an_axis_out_of_the_plane(tmp_path):
    text = BOLT_SPEC.split("[lock]")[0]
    _spec_error(
        tmp_path,
        text,
        errors.JointAxisError,
        "FL_HAA",
        "xyz='1 0 0'",
        "+y or -y",
        source=bolt_urdf_path(),
    )


def test_spec_leg_with_three_joints(tmp_path, walker_urdf):
    # a pelvis joint about y between the torso and the left hip: hip, knee and one more
    doc = etree.parse(str(walker_urdf))
    root = doc.getroot()
    pelvis = etree.SubElement(root, "link", name="pelvis_l")
    pelvis.append(
        etree.fromstring(
            '<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" '
            'izz="0.01"/></inertial>'
        )
    )
    hip = root.find("joint[@name='jl1']")
    hip.find("parent").set("link", "pelvis_l")
    root.append(
        etree.fromstring(
            '<joint name="jl0" type="revolute"><parent link="body"/><child link="pelvis_l"/>'
            '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="10"/></joint>'
        )
    )
    path = tmp_path / "three.urdf"
    doc.write(str(path))
    text = (
        '[legs.left]\nhip = "jl1"\nknee = "jl2"\nfoot = "toe_l"\n'
        '[legs.right]\nhip = "jr1"\nknee = "jr2"\nfoot = "toe_r"\n'
    )
    _spec_error(
        tmp_path, text, errors.LegStructureError, "'jl0'", "'jl1'", "three joints", source=path
    )
    with pytest.raises(errors.LegStructureError, match="more than two joints"):
        rp.load_biped(path)  # automatic detection says the same
    robot = rp.load_biped(path, lock={"jl0": 0.0})  # locking it gives a five-link biped again
    assert robot.total_mass == pytest.approx(33.0)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("legs = 3\n", "[legs]"),
        ('[legs.left]\nhip = "FL_HFE"\n[legs.right]\n', "[legs.left]"),
        ("[lock]\nFL_HAA = 'zero'\n", "[lock] FL_HAA"),
        ("[limits]\ntorq = 2\n", "unknown keys ['torq']"),
        ("robot = 'bolt'\n", "unknown keys ['robot']"),
        ("knee = 'sideways'\n", "expected one of ('forward', 'backward')"),
        ("[lock\n", "not valid TOML"),
    ],
)
def test_malformed_spec(tmp_path, text, fragment):
    _spec_error(tmp_path, text, errors.RobotSpecError, fragment, "spec.toml")


def test_unknown_builtin_or_missing_spec(tmp_path):
    with pytest.raises(errors.URDFNotFoundError, match="nosuch"):
        rp.load_biped("nosuch")
    with pytest.raises(errors.RobotSpecError, match="no such file"):
        rp.load_biped(tmp_path / "nosuch.toml")
