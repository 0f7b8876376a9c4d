"""A biped of your own: write a URDF, describe it with a spec, and solve a step for it.

    python examples/custom_biped.py --output walker          # 10 x 40 cm stairs
    python examples/custom_biped.py --fast --output walker   # level ground, fewer iterations

The robot is the five-link walker of the hybrid-zero-dynamics literature (Westervelt, Grizzle et
al.: torso 12 kg, femurs 6.8 kg, tibias 3.2 kg; 0.625 / 0.4 / 0.4 m), written as a URDF that is
deliberately not laid out like RABBIT's: the legs sit off the plane at y = +-0.12 m, the right
knee turns about -y, and the joint names follow no convention. The spec (a dict here; the same
keys as a TOML file passed with ``--spec``) names the hips, knees and feet, the head frame and
this robot's default limits. The map to the paper's coordinates comes from the model.

Writes OUTPUT/walker.urdf, OUTPUT/walker.toml (the spec as TOML, for the CLI) and
OUTPUT/solution.json. ``RABBIT_PIN_FAST=1`` is the same as ``--fast``. Exit status 0 when the
step is a feasible optimum.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import rabbit_pin as rp

#: (mass [kg], inertia about the COM, y axis [kg m^2], length [m], COM distance from the
#: proximal joint [m]) of each segment
TORSO = (12.0, 1.33, 0.625, 0.24)
FEMUR = (6.8, 0.47, 0.4, 0.11)
TIBIA = (3.2, 0.20, 0.4, 0.24)

#: The spec: the same keys as a spec TOML ([legs.left], [legs.right], [limits], ...)
SPEC = {
    "head_frame": "head",
    "legs": {
        "left": {"hip": "jl1", "knee": "jl2", "foot": "toe_l"},
        "right": {"hip": "jr1", "knee": "jr2", "foot": "toe_r"},
    },
    "limits": {"normal_force": 10.0, "tau_v": 1.0},  # N, N m
}


def _inertial(mass: float, iyy: float, z: float) -> str:
    return (
        f'<inertial><origin xyz="0 0 {z}" rpy="0 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{iyy}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{iyy}"/></inertial>'
    )


def walker_urdf(name: str = "hzd_walker") -> str:
    """URDF text of the five-link walker (the same robot as ``tests/five_link_urdf.py``)."""
    parts = [
        f'<?xml version="1.0"?>\n<robot name="{name}">',
        f'<link name="body">{_inertial(TORSO[0], TORSO[1], TORSO[3])}</link>',
        '<link name="head"/>',
        '<joint name="neck" type="fixed"><parent link="body"/><child link="head"/>'
        f'<origin xyz="0 0 {TORSO[2]}" rpy="0 0 0"/></joint>',
    ]
    for side, y, ky in (("l", 0.12, 1), ("r", -0.12, -1)):
        lo, hi = (0.0, 2.4) if ky > 0 else (-2.4, 0.0)  # the -y knee's range is mirrored
        parts += [
            f'<link name="thigh_{side}">{_inertial(FEMUR[0], FEMUR[1], -FEMUR[3])}</link>',
            f'<link name="shank_{side}">{_inertial(TIBIA[0], TIBIA[1], -TIBIA[3])}</link>',
            f'<link name="toe_{side}"/>',
            f'<joint name="j{side}1" type="revolute"><parent link="body"/>'
            f'<child link="thigh_{side}"/><origin xyz="0 {y} 0" rpy="0 0 0"/>'
            '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="150" velocity="10"/>'
            "</joint>",
            f'<joint name="j{side}2" type="revolute"><parent link="thigh_{side}"/>'
            f'<child link="shank_{side}"/><origin xyz="0 0 {-FEMUR[2]}" rpy="0 0 0"/>'
            f'<axis xyz="0 {ky} 0"/><limit lower="{lo}" upper="{hi}" effort="150" '
            'velocity="10"/></joint>',
            f'<joint name="j{side}3" type="fixed"><parent link="shank_{side}"/>'
            f'<child link="toe_{side}"/><origin xyz="0 {0.02 if y > 0 else -0.02} '
            f'{-TIBIA[2]}" rpy="0 0 0"/></joint>',
        ]
    parts.append("</robot>\n")
    return "\n".join(parts)


def spec_toml(spec: dict, urdf: str) -> str:
    """The spec dict as a TOML file for ``rabbit-pin ... --robot walker.toml``."""
    lines = [f'urdf = "{urdf}"', f'head_frame = "{spec["head_frame"]}"', ""]
    for side, leg in spec["legs"].items():
        lines += [f"[legs.{side}]", *(f'{k} = "{v}"' for k, v in leg.items()), ""]
    lines += ["[limits]", *(f"{k} = {v}" for k, v in spec["limits"].items())]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", "-o", default="walker", help="directory for the files")
    ap.add_argument("--fast", action="store_true", help="level ground, fewer iterations")
    args = ap.parse_args(argv)
    fast = args.fast or os.environ.get("RABBIT_PIN_FAST") == "1"

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    urdf = out / "walker.urdf"
    urdf.write_text(walker_urdf())
    (out / "walker.toml").write_text(spec_toml(SPEC, urdf.name))

    robot = rp.load_biped(urdf, spec=SPEC)
    limits = rp.limits_for(robot)  # torque and speed from the URDF, the rest from the spec
    print(f"loaded {urdf}: {robot.total_mass:.1f} kg; limits {limits}")
    rise = 0.0 if fast else 0.1
    problem = rp.stair_problem(robot, rise=rise, tread=0.4, knee_bend=0.1, limits=limits)
    sol = rp.solve(problem, robot, maxiter=500 if fast else 2000)
    print(sol.table())
    print(sol.message)
    print(f"wrote {sol.save(out)}")
    return 0 if sol.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
