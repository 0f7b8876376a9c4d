"""Bad URDFs as lxml edits of the real ``models/rabbit.urdf`` (used by test_model_urdf and
test_cli)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from lxml import etree

RABBIT_URDF = Path(__file__).resolve().parent.parent / "models" / "rabbit.urdf"


Q_TABLE2_INITIAL = np.array([0.2618, 1.3140, -1.2267, -0.0219, 0.0])  # paper's Table 2


WEIGHT = 40.0 * 9.81  # [N] RABBIT's total weight


def _parse() -> etree._ElementTree:
    return etree.parse(str(RABBIT_URDF))


def _find(doc: etree._ElementTree, tag: str, name: str) -> etree._Element:
    found = doc.getroot().findall(f"{tag}[@name='{name}']")
    assert len(found) == 1, f"models/rabbit.urdf should have one <{tag} name={name!r}>"
    return found[0]


def _link(doc: etree._ElementTree, name: str) -> etree._Element:
    return _find(doc, "link", name)


def _joint(doc: etree._ElementTree, name: str) -> etree._Element:
    return _find(doc, "joint", name)


def _write(doc: etree._ElementTree, tmp_path: Path, name: str = "bad.urdf") -> Path:
    path = tmp_path / name
    doc.write(str(path), xml_declaration=True, encoding="utf-8")
    return path


def _edited(tmp_path: Path, edit: Callable[[etree._ElementTree], None]) -> Path:
    doc = _parse()
    edit(doc)
    return _write(doc, tmp_path)


def _set(element: etree._Element, **attrs: str) -> None:
    for key, value in attrs.items():
        assert element.get(key) is not None, f"{element.tag} has no attribute {key!r} to replace"
        element.set(key, value)


def _with_attrs(tmp_path: Path, tag: str, name: str, sub: str | None, **attrs: str) -> Path:
    """Copy of the URDF with attributes of ``<tag name=name>`` (or of its ``sub`` path) replaced."""
    doc = _parse()
    element = _find(doc, tag, name)
    if sub is not None:
        element = element.find(sub)
        assert element is not None, f"<{tag} name={name!r}> has no <{sub}>"
    _set(element, **attrs)
    return _write(doc, tmp_path)


def missing_file(tmp_path: Path) -> Path:
    return tmp_path / "no_such_robot.urdf"


def malformed_xml(tmp_path: Path) -> Path:
    text = RABBIT_URDF.read_text()
    assert "</link>" in text
    path = tmp_path / "bad.urdf"
    path.write_text(text.replace("</link>", "", 1))  # the first <link> is never closed
    return path


def root_not_robot(tmp_path: Path) -> Path:
    def edit(doc: etree._ElementTree) -> None:
        doc.getroot().tag = "model"

    return _edited(tmp_path, edit)


def mass_five(tmp_path: Path) -> Path:
    return _with_attrs(tmp_path, "link", "left_tibia", "inertial/mass", value="five")


def prismatic_knee(tmp_path: Path) -> Path:
    return _with_attrs(tmp_path, "joint", "left_knee", None, type="prismatic")


def knee_axis_x(tmp_path: Path) -> Path:
    return _with_attrs(tmp_path, "joint", "left_knee", "axis", xyz="1 0 0")


def leg_without_foot(tmp_path: Path) -> Path:
    def edit(doc: etree._ElementTree) -> None:
        doc.getroot().remove(_link(doc, "left_foot"))
        doc.getroot().remove(_joint(doc, "left_foot_joint"))

    return _edited(tmp_path, edit)
