"""The planar model built from a URDF (``rabbit_pin.model.build``, ``load``): Table 1 of RABBIT,
Bolt reduced to the sagittal plane, its meshes."""

from __future__ import annotations

from pathlib import Path

import pytest
from lxml import etree


def test_model_reads_table1(robot):
    assert robot.total_mass == pytest.approx(40.0)
    assert robot.torso_mass == pytest.approx(20.0)
    assert robot.torso_length == pytest.approx(0.625)
    for leg in robot.legs.values():
        assert (leg.femur_length, leg.tibia_length) == pytest.approx((0.4, 0.4))
        assert (leg.femur_mass, leg.tibia_mass) == pytest.approx((6.8, 3.2))
    assert [robot.model.names[i] for i in (1, 2, 3)] == ["base_x", "base_z", "base_pitch"]
    assert robot.legs["left"].foot_frame == "left_foot"
    assert len(robot.visual_model.geometryObjects) > 0
    lim = robot.joint_limits["left_knee"]
    assert lim.lower == 0.0 and lim.effort == 150.0 and lim.velocity == 10.0


def test_bolt_reduced_to_the_sagittal_plane(bolt):
    assert bolt.name == "bolt"
    assert bolt.lock == {"FL_HAA": 0.0, "FR_HAA": 0.0}
    assert [bolt.model.names[j] for j in range(1, bolt.model.njoints)] == [
        "base_x",
        "base_z",
        "base_pitch",
        "FL_HFE",
        "FL_KFE",
        "FR_HFE",
        "FR_KFE",
    ]
    for leg in bolt.legs.values():
        assert leg.hip_axis == 1.0 and leg.knee_axis == 1.0  # +y after locking HAA at 0
        assert leg.femur_length == pytest.approx(0.2, abs=1e-12)  # x-z distance; y ignored
        assert leg.tibia_length == pytest.approx(0.2, abs=1e-12)
    # every mass of the URDF is in the reduced model (shoulders merged into the torso)
    root = etree.parse(str(bolt.urdf_path)).getroot()
    masses = [float(m.get("value")) for m in root.iter("mass")]
    assert bolt.total_mass == pytest.approx(sum(masses), rel=1e-12)
    assert {j: (lim.effort, lim.velocity) for j, lim in bolt.joint_limits.items()} == {
        j: (1000.0, 1000.0) for j in ("FL_HFE", "FL_KFE", "FR_HFE", "FR_KFE")
    }


def test_bolt_visuals_are_its_stl_meshes(bolt):
    import meshcat.geometry as mg

    meshes = [g.meshPath for g in bolt.visual_model.geometryObjects]
    assert len(meshes) == 9 and all(m.endswith(".stl") and Path(m).is_file() for m in meshes)
    # the viewer hands these files to Meshcat: each must parse as an STL mesh
    for m in set(meshes):
        assert len(mg.StlMeshGeometry.from_file(m).contents.data) > 1000
