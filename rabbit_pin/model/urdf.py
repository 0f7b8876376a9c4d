"""URDF checks that Pinocchio does not make.

Pinocchio's parser loads ``mass="five"`` as 0 and accepts any inertia; these checks read the XML
themselves (lxml keeps line numbers) and raise a specific :class:`~rabbit_pin.errors.URDFError`
subclass that names the file, the element, its line, the value and what was expected.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from ..errors import (
    InvalidInertiaError,
    InvalidMassError,
    JointLimitError,
    LegStructureError,
    UnsupportedJointError,
    URDFNotFoundError,
    URDFSyntaxError,
)

MOVING_JOINT_TYPES = ("revolute",)
#: Joint types Pinocchio would accept but a planar biped with q = joint angles cannot use.
REJECTED_JOINT_TYPES = ("prismatic", "continuous", "floating", "planar")


@dataclass(frozen=True)
class JointLimits:
    """Limits of one revolute joint, as written in its URDF ``<limit>``.

    Attributes
    ----------
    lower, upper : float [rad]
    effort : float [N m]
    velocity : float [rad/s]
    """

    lower: float
    upper: float
    effort: float
    velocity: float


@dataclass(frozen=True)
class URDFTree:
    """The parts of a URDF's tree that the biped builder needs."""

    path: Path
    root_link: str
    #: joint name -> (type, parent link, child link)
    joints: dict[str, tuple[str, str, str]]
    limits: dict[str, JointLimits]
    #: link names that carry an ``<inertial>``
    massive_links: frozenset[str]
    #: revolute joint name -> "joint 'name' (line N) with <axis xyz='...'> and <origin rpy='...'>"
    axis_sources: dict[str, str]

    def child_joints(self, link: str) -> list[str]:
        return [name for name, (_, parent, _) in self.joints.items() if parent == link]


def _where(element: etree._Element, kind: str, name: str) -> str:
    return f"{kind} '{name}' (line {element.sourceline})"


def _number(path: Path, element: etree._Element, attr: str, what: str, error: type) -> float:
    raw = element.get(attr)
    try:
        value = float(raw)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise error(path, f"{what}: {attr}={raw!r} is not a number") from None
    if not math.isfinite(value):
        raise error(path, f"{what}: {attr}={raw!r} is not finite")
    return value


def read_urdf(path: str | Path) -> URDFTree:
    """Parse and check a URDF file.

    Checks that the file exists and is XML with a ``<robot>`` root; every ``<inertial>`` has a
    positive finite mass and a symmetric positive-definite inertia satisfying the triangle
    inequality (I_xx + I_yy >= I_zz and permutations); every child of a moving joint and the root
    link have an ``<inertial>``; every joint is revolute or fixed; every revolute joint has a
    ``<limit>`` with lower < upper and positive effort and velocity.

    Raises
    ------
    URDFNotFoundError, URDFSyntaxError, InvalidMassError, InvalidInertiaError,
    UnsupportedJointError, JointLimitError
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"urdf_path={path!r}; expected the path of a URDF file")
    path = Path(path)
    if path.is_dir():
        raise URDFNotFoundError(path, "is a directory; expected the path of a URDF file")
    if not path.is_file():
        raise URDFNotFoundError(path, "no such file; expected the path of a URDF robot description")
    try:
        root = etree.parse(str(path)).getroot()
    except etree.XMLSyntaxError as exc:
        raise URDFSyntaxError(path, f"malformed XML: {exc}") from None
    except OSError as exc:
        raise URDFNotFoundError(path, f"cannot be read: {exc}") from None
    if root.tag != "robot":
        raise URDFSyntaxError(path, f"the root element is <{root.tag}>; expected <robot>")

    # Links hung on a fixed joint may be massless frames (e.g. a foot marker with mass 0).
    fixed_children = {
        c.get("link")
        for j in root.findall("joint")
        if j.get("type") == "fixed"
        for c in j.findall("child")
    }
    links = {}
    massive = set()
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise URDFSyntaxError(path, f"a <link> without a name (line {link.sourceline})")
        links[name] = link
        inertial = link.find("inertial")
        if inertial is not None:
            if _check_inertial(path, name, inertial, name in fixed_children):
                massive.add(name)

    joints, limits, axis_sources = _read_joints(path, root, links, massive)
    children = {c for _, _, c in joints.values()}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise URDFSyntaxError(path, f"expected one root link, found {len(roots)}: {roots}")
    if roots[0] not in massive:
        raise InvalidMassError(
            path, f"root link '{roots[0]}' has no <inertial>; expected the torso's mass and inertia"
        )
    return URDFTree(path, roots[0], joints, limits, frozenset(massive), axis_sources)


def _read_joints(path: Path, root, links: dict, massive: set) -> tuple[dict, dict, dict]:
    """Every ``<joint>``: (type, parent, child), the revolute joints' limits and axis sources."""
    joints: dict[str, tuple[str, str, str]] = {}
    limits: dict[str, JointLimits] = {}
    axis_sources: dict[str, str] = {}
    for joint in root.findall("joint"):
        name = joint.get("name") or f"<unnamed joint at line {joint.sourceline}>"
        jtype = joint.get("type")
        where = _where(joint, "joint", name)
        if jtype in REJECTED_JOINT_TYPES:
            raise UnsupportedJointError(
                path,
                f"{where} has type={jtype!r}; expected 'revolute' (about +-y) or 'fixed': "
                "a planar point-foot biped is driven by revolute hips and knees only",
            )
        if jtype not in ("revolute", "fixed"):
            raise URDFSyntaxError(path, f"{where} has an unknown type={jtype!r}")
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise URDFSyntaxError(path, f"{where} needs a <parent link=...> and a <child link=...>")
        plink, clink = parent.get("link"), child.get("link")
        for role, lname in (("parent", plink), ("child", clink)):
            if lname not in links:
                raise URDFSyntaxError(path, f"{where}: {role} link {lname!r} is not defined")
        joints[name] = (jtype, plink, clink)
        if jtype == "revolute":
            limits[name] = _read_limit(path, joint, where)
            axis, origin = joint.find("axis"), joint.find("origin")
            xyz = "missing, default '1 0 0'" if axis is None else repr(axis.get("xyz"))
            rpy = "'0 0 0'" if origin is None else repr(origin.get("rpy", "0 0 0"))
            axis_sources[name] = f"{where} with <axis xyz={xyz}> and <origin rpy={rpy}>"
            if clink not in massive:
                raise InvalidMassError(
                    path,
                    f"link '{clink}' (line {links[clink].sourceline}), moved by {where}, has no "
                    "<inertial>; expected a positive mass and inertia",
                )

    return joints, limits, axis_sources


def _check_inertial(path: Path, link: str, inertial: etree._Element, may_be_massless: bool) -> bool:
    """Check one ``<inertial>``; False if it is a massless frame (allowed on a fixed joint)."""
    where = f"link '{link}' (line {inertial.sourceline})"
    mass = inertial.find("mass")
    if mass is None:
        raise InvalidMassError(path, f"{where}: <inertial> has no <mass>; expected a positive mass")
    m = _number(path, mass, "value", f"{where} <mass>", InvalidMassError)
    if m == 0.0 and may_be_massless:
        return False
    if m <= 0.0:
        raise InvalidMassError(
            path, f"{where}: mass value={mass.get('value')!r}; expected a positive mass in kg"
        )
    tensor = inertial.find("inertia")
    if tensor is None:
        raise InvalidInertiaError(path, f"{where}: <inertial> has no <inertia>")
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = {n: _number(path, tensor, n, f"{where} <inertia>", InvalidInertiaError) for n in names}
    inertia = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    eig = np.linalg.eigvalsh(inertia)
    values = ", ".join(f"{n}={tensor.get(n)}" for n in names)
    if eig[0] <= 0.0:
        raise InvalidInertiaError(
            path,
            f"{where}: inertia ({values}) is not positive definite (smallest principal moment "
            f"{eig[0]:.6g}); expected a physical rigid-body inertia in kg m^2",
        )
    tol = 1e-9 * eig[-1]
    if eig[0] + eig[1] < eig[2] - tol:
        raise InvalidInertiaError(
            path,
            f"{where}: inertia ({values}) violates the triangle inequality (principal moments "
            f"{eig[0]:.6g} + {eig[1]:.6g} < {eig[2]:.6g}); no rigid body has it",
        )
    return True


def _read_limit(path: Path, joint: etree._Element, where: str) -> JointLimits:
    limit = joint.find("limit")
    if limit is None:
        raise JointLimitError(
            path, f"{where} has no <limit>; expected lower, upper, effort and velocity"
        )
    vals = {
        a: _number(path, limit, a, f"{where} <limit>", JointLimitError)
        for a in ("lower", "upper", "effort", "velocity")
    }
    if not vals["lower"] < vals["upper"]:
        raise JointLimitError(
            path, f"{where}: lower={vals['lower']} >= upper={vals['upper']}; expected lower < upper"
        )
    for a in ("effort", "velocity"):
        if vals[a] <= 0.0:
            raise JointLimitError(path, f"{where}: {a}={vals[a]}; expected a positive limit")
    return JointLimits(**vals)


def lock_joints(tree: URDFTree, lock: dict[str, float]) -> URDFTree:
    """The tree with the revolute joints of ``lock`` made fixed (at the given angles, rad).

    Raises
    ------
    LegStructureError
        A joint to lock is not a revolute joint of the URDF (the message lists the candidates).
    JointLimitError
        A lock value is outside the joint's URDF range.
    """
    joints = dict(tree.joints)
    limits = dict(tree.limits)
    axis_sources = dict(tree.axis_sources)
    for name, value in lock.items():
        if name not in tree.limits:
            raise LegStructureError(
                tree.path,
                f"joint to lock {name!r} is not a revolute joint of the URDF; candidates: "
                f"{sorted(tree.limits)}",
            )
        lim = tree.limits[name]
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise JointLimitError(
                tree.path,
                f"lock value of joint {name!r} = {value!r}; expected a finite angle in rad",
            )
        if not lim.lower <= value <= lim.upper:
            raise JointLimitError(
                tree.path,
                f"joint {name!r} locked at {value} rad, outside its range "
                f"[{lim.lower}, {lim.upper}]",
            )
        _, parent, child = joints[name]
        joints[name] = ("fixed", parent, child)
        del limits[name], axis_sources[name]
    return URDFTree(tree.path, tree.root_link, joints, limits, tree.massive_links, axis_sources)


def mesh_package_dirs(path: Path) -> list[str]:
    """Directories that resolve the URDF's ``package://NAME/...`` mesh references.

    For each package NAME the URDF's own folder and its ancestors are searched for a child
    folder NAME (how installed description packages such as example-robot-data are laid out).
    """
    path = Path(path).resolve()
    names = set()
    try:
        for el in etree.parse(str(path)).getroot().iter("mesh"):
            fn = el.get("filename", "")
            if fn.startswith("package://"):
                names.add(fn[len("package://") :].split("/", 1)[0])
    except (OSError, etree.XMLSyntaxError):
        pass
    dirs = [str(path.parent)]
    for name in sorted(names):
        for folder in path.parents:
            if (folder / name).is_dir():
                if str(folder) not in dirs:
                    dirs.append(str(folder))
                break
    return dirs
