"""Write a planar five-link biped URDF from :class:`reference_model.PlanarBipedParams`.

The third robot of issue 6 is the five-link walker used in the HZD literature (Westervelt,
Grizzle et al.; torso 12 kg, I 1.33 kg m^2, COM 0.24 m above the hip, femur 6.8 kg, I 0.47,
COM 0.11 m below the hip, tibia 3.2 kg, I 0.20, COM 0.24 m below the knee, lengths 0.625 / 0.4 /
0.4 m). The URDF is deliberately not laid out like ``models/rabbit.urdf`` so that the loader has
to derive the map to paper coordinates from the model: the legs sit off the sagittal plane
(y = +-0.12 m, feet a further +-0.02 m out), the right knee turns about -y (its range mirrored),
and the joint names follow no convention (legs found automatically, head frame named "head").

Run as a script to write it: ``python tests/five_link_urdf.py walker.urdf``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from reference_model import PlanarBipedParams

HZD_WALKER = PlanarBipedParams(
    torso_mass=12.0,
    torso_inertia=1.33,
    torso_length=0.625,
    torso_com=0.24,
    femur_mass=6.8,
    femur_inertia=0.47,
    femur_length=0.4,
    femur_com=0.11,
    tibia_mass=3.2,
    tibia_inertia=0.20,
    tibia_length=0.4,
    tibia_com=0.24,
)


def _inertial(mass: float, iyy: float, z: float) -> str:
    return (
        f'<inertial><origin xyz="0 0 {z}" rpy="0 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{iyy}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{iyy}"/></inertial>'
    )


def five_link_urdf(p: PlanarBipedParams = HZD_WALKER, name: str = "hzd_walker") -> str:
    """URDF text of the planar five-link biped with parameters ``p`` (see the module doc)."""
    parts = [
        f'<?xml version="1.0"?>\n<robot name="{name}">',
        f'<link name="body">{_inertial(p.torso_mass, p.torso_inertia, p.torso_com)}</link>',
        '<link name="head"/>',
        '<joint name="neck" type="fixed"><parent link="body"/><child link="head"/>'
        f'<origin xyz="0 0 {p.torso_length}" rpy="0 0 0"/></joint>',
    ]
    for side, y, ky in (("l", 0.12, 1), ("r", -0.12, -1)):
        lo, hi = (0.0, 2.4) if ky > 0 else (-2.4, 0.0)
        parts += [
            f'<link name="thigh_{side}">'
            f"{_inertial(p.femur_mass, p.femur_inertia, -p.femur_com)}</link>",
            f'<link name="shank_{side}">'
            f"{_inertial(p.tibia_mass, p.tibia_inertia, -p.tibia_com)}</link>",
            f'<link name="toe_{side}"/>',
            f'<joint name="j{side}1" type="revolute"><parent link="body"/>'
            f'<child link="thigh_{side}"/><origin xyz="0 {y} 0" rpy="0 0 0"/>'
            '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="150" velocity="10"/>'
            "</joint>",
            f'<joint name="j{side}2" type="revolute"><parent link="thigh_{side}"/>'
            f'<child link="shank_{side}"/><origin xyz="0 0 {-p.femur_length}" rpy="0 0 0"/>'
            f'<axis xyz="0 {ky} 0"/><limit lower="{lo}" upper="{hi}" effort="150" '
            'velocity="10"/></joint>',
            f'<joint name="j{side}3" type="fixed"><parent link="shank_{side}"/>'
            f'<child link="toe_{side}"/><origin xyz="0 {0.02 if y > 0 else -0.02} '
            f'{-p.tibia_length}" rpy="0 0 0"/></joint>',
        ]
    parts.append("</robot>\n")
    return "\n".join(parts)


def write_five_link_urdf(path: str | Path, p: PlanarBipedParams = HZD_WALKER) -> Path:
    path = Path(path)
    path.write_text(five_link_urdf(p))
    return path


if __name__ == "__main__":
    print(write_five_link_urdf(sys.argv[1] if len(sys.argv) > 1 else "hzd_walker.urdf"))
