"""A robot's motors: the optional ``[motors]`` table of a robot spec.

A URDF says nothing about motors, so a robot has a motor model only if its spec gives one::

    [motors]
    regeneration = false     # optional (default false): a motor's negative electrical power
                             # is lost; true: it returns to the supply and counts negative

    [motors.left_hip]        # one table per hip and knee joint, by its URDF name
    gear_ratio = 50.0        # G: motor turns per joint turn
    torque_constant = 0.1    # k_t [N m / A] at the motor shaft (= back-emf constant [V s / rad])
    resistance = 0.5         # R [ohm]: the winding's resistance
    viscous = 0.0            # optional: viscous friction [N m s / rad], at the joint
    coulomb = 0.0            # optional: Coulomb friction [N m], at the joint

:mod:`rabbit_pin.energy` turns it into electrical power: a joint that applies torque tau at rate
omega draws the current i = (tau + tau_f) / (G k_t), tau_f = viscous omega + coulomb sign(omega)
the friction its motor overcomes, and the power P = (tau + tau_f) omega + R i^2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..errors import RobotSpecError

#: A motor's keys in its table: (name, required, lower bound, whether the bound is included).
MOTOR_KEYS = (
    ("gear_ratio", True, 0.0, False),
    ("torque_constant", True, 0.0, False),
    ("resistance", True, 0.0, True),
    ("viscous", False, 0.0, True),
    ("coulomb", False, 0.0, True),
)


@dataclass(frozen=True)
class Motor:
    """One joint's motor and gearbox (ideal gearbox: no loss but the friction given).

    Attributes
    ----------
    gear_ratio : float
        G > 0: motor shaft turns per joint turn.
    torque_constant : float [N m / A]
        k_t > 0 at the motor shaft (in SI units also the back-emf constant [V s / rad]).
    resistance : float [ohm]
        R >= 0, the winding's resistance (copper losses R i^2).
    viscous : float [N m s / rad]
        Viscous friction at the joint (>= 0).
    coulomb : float [N m]
        Coulomb friction at the joint (>= 0).
    """

    gear_ratio: float
    torque_constant: float
    resistance: float
    viscous: float = 0.0
    coulomb: float = 0.0

    @property
    def copper(self) -> float:
        """R / (G k_t)^2 [W / (N m)^2]: the copper losses per squared joint torque."""
        return self.resistance / (self.gear_ratio * self.torque_constant) ** 2


@dataclass(frozen=True)
class Motors:
    """The motor model of a robot: a :class:`Motor` per hip and knee joint (URDF names).

    Attributes
    ----------
    joints : dict[str, Motor]
    regeneration : bool
        True: a motor's negative electrical power (braking) returns to the supply and counts
        negative in the electrical energy; False: it is lost (counted as zero).
    source : str
        The spec the table comes from (for messages).
    """

    joints: dict[str, Motor] = field(default_factory=dict)
    regeneration: bool = False
    source: str = "arguments"

    def check_joints(self, names: tuple[str, ...]) -> None:
        """Refuse a table that misses one of the robot's actuated joints ``names`` or names
        another joint (RobotSpecError naming the spec and the joints)."""
        missing = [n for n in names if n not in self.joints]
        unknown = sorted(set(self.joints) - set(names))
        if missing or unknown:
            what = [f"no [motors.{n}]" for n in missing] + [f"[motors.{n}]" for n in unknown]
            raise RobotSpecError(
                self.source,
                f"{', '.join(what)}; expected one table per hip and knee joint: "
                + ", ".join(f"[motors.{n}]" for n in names),
            )

    def to_dict(self) -> dict:
        """The table as plain values (what the spec's TOML holds)."""
        out: dict = {"regeneration": self.regeneration}
        for name, m in self.joints.items():
            out[name] = {key: getattr(m, key) for key, *_ in MOTOR_KEYS}
        return out


def _motor(table: object, where: str, source: str) -> Motor:
    if not isinstance(table, Mapping):
        raise RobotSpecError(source, f"{where} = {table!r}; expected a table of motor data")
    known = [key for key, *_ in MOTOR_KEYS]
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise RobotSpecError(
            source, f"{where} has unknown keys {unknown}; expected some of {known}"
        )
    values = {}
    for key, required, low, closed in MOTOR_KEYS:
        if key not in table:
            if required:
                raise RobotSpecError(source, f"{where} has no {key}; expected {known[:3]} at least")
            continue
        v = table[key]
        ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
        if not ok or not (v >= low if closed else v > low):
            bound = f">= {low:g}" if closed else f"> {low:g}"
            raise RobotSpecError(source, f"{where} {key} = {v!r}; expected a finite number {bound}")
        values[key] = float(v)
    return Motor(**values)


def motors_from_table(table: object, source: str) -> Motors:
    """The ``[motors]`` table of a spec, every value checked (RobotSpecError naming the spec,
    the table and the key)."""
    if not isinstance(table, Mapping):
        raise RobotSpecError(source, f"[motors] = {table!r}; expected a table of joint tables")
    regen = table.get("regeneration", False)
    if not isinstance(regen, bool):
        raise RobotSpecError(source, f"[motors] regeneration = {regen!r}; expected true or false")
    joints = {
        str(name): _motor(sub, f"[motors.{name}]", source)
        for name, sub in table.items()
        if name != "regeneration"
    }
    if not joints:
        raise RobotSpecError(source, "[motors] has no joint tables; expected [motors.JOINT] ones")
    return Motors(joints, regen, source)
