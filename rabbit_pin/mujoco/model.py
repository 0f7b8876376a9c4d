"""The MuJoCo model of a biped: the MJCF generated from its Pinocchio model
(:func:`mjcf`, see :mod:`rabbit_pin.mujoco`) and the compiled model read in Pinocchio's
coordinates and order (:class:`MujocoBiped`)."""

from __future__ import annotations

import numpy as np

from rabbit_pin.errors import InvalidArgumentError, RabbitPinError

try:
    import mujoco
except ImportError:  # pragma: no cover - the optional extra
    mujoco = None

#: Contact and integration parameters of the generated model.
CONTACT = {
    "timestep": 2e-4,
    "integrator": "Euler",
    "cone": "elliptic",
    "condim": 3,
    "impratio": 10.0,
    "solref": (0.002, 1.0),
    "solimp": (0.95, 0.99, 0.001),
    "foot_radius": 0.005,
    "margin": 0.001,
}

MISSING = "MuJoCo is not installed: pip install 'rabbit-pin[mujoco]'"


def require_mujoco():
    """The ``mujoco`` module; a :class:`RabbitPinError` naming the extra if it is missing."""
    if mujoco is None:
        raise RabbitPinError(MISSING)
    return mujoco


def numbers(v) -> str:
    """The numbers of ``v``, space-separated, at full precision (an MJCF attribute)."""
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.zeros(4)
    require_mujoco().mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def joint_xml(model, jid: int) -> str:
    """The ``<joint>`` of Pinocchio joint ``jid`` (1-dof revolute or prismatic)."""
    j = model.joints[jid]
    kind = j.shortname()
    axes = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}
    if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        typ, axis = "hinge", axes[kind[-1]]
    elif kind in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        typ, axis = "slide", axes[kind[-1]]
    elif kind == "JointModelRevoluteUnaligned":
        typ, axis = "hinge", j.extract().axis
    elif kind == "JointModelPrismaticUnaligned":
        typ, axis = "slide", j.extract().axis
    else:
        raise InvalidArgumentError(
            f"joint {model.names[jid]!r} is a {kind}; the MuJoCo export takes 1-dof revolute "
            "and prismatic joints"
        )
    return f'<joint name="{model.names[jid]}" type="{typ}" axis="{numbers(axis)}"/>'


def inertial_xml(model, jid: int) -> str:
    """The ``<inertial>`` of joint ``jid``'s body: mass, COM lever, full 3x3 inertia."""
    Y = model.inertias[jid]
    m = max(float(Y.mass), 1e-12)
    I = np.array(Y.inertia)  # noqa: E741 - about the COM, joint frame
    full = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    return f'<inertial pos="{numbers(Y.lever)}" mass="{m:.17g}" fullinertia="{numbers(full)}"/>'


class BodyTree:
    """The ``<body>`` tree of a Biped's Pinocchio model, from the torso (joint 3) down."""

    def __init__(self, robot, radius: float, contact_attrs: str) -> None:
        model = self.model = robot.model
        self.radius, self.contact_attrs = radius, contact_attrs
        self.feet: dict[int, list] = {}
        for leg in robot.legs.values():
            fr = model.frames[model.getFrameId(leg.foot_frame)]
            self.feet.setdefault(int(fr.parentJoint), []).append(
                (leg.name, fr.placement.translation)
            )
        self.children: dict[int, list[int]] = {}
        for jid in range(4, model.njoints):
            self.children.setdefault(int(model.parents[jid]), []).append(jid)

    def body(self, jid: int, depth: int) -> list[str]:
        """The lines of joint ``jid``'s body and its subtree, indented ``depth`` levels."""
        model, r, pad = self.model, self.radius, "  " * depth
        if jid == 3:
            P = model.jointPlacements[1] * model.jointPlacements[2] * model.jointPlacements[3]
            joints = [joint_xml(model, j) for j in (1, 2, 3)]
        else:
            P = model.jointPlacements[jid]
            joints = [joint_xml(model, jid)]
        name = "torso" if jid == 3 else model.names[jid] + "_link"
        pose = f'pos="{numbers(P.translation)}" quat="{numbers(quaternion(P.rotation))}"'
        out = [f'{pad}<body name="{name}" {pose}>']
        out += [f"{pad}  {x}" for x in joints]
        out.append(f"{pad}  {inertial_xml(model, jid)}")
        for leg, pos in self.feet.get(jid, []):
            out.append(
                f'{pad}  <geom name="{leg}_foot" type="sphere" size="{r:.17g}" '
                f'pos="{numbers(pos)}" contype="1" conaffinity="2" {self.contact_attrs}/>'
            )
            out.append(f'{pad}  <site name="{leg}_foot" pos="{numbers(pos)}" size="{r:.17g}"/>')
        for child in self.children.get(jid, []):
            cp = model.jointPlacements[child].translation
            if np.linalg.norm(cp) > 1e-9:  # a visual-only link to the child joint
                out.append(
                    f'{pad}  <geom type="capsule" fromto="0 0 0 {numbers(cp)}" size="0.01" '
                    'contype="0" conaffinity="0" group="1" mass="0"/>'
                )
            out += self.body(child, depth + 1)
        for _leg, pos in self.feet.get(jid, []):
            out.append(
                f'{pad}  <geom type="capsule" fromto="0 0 0 {numbers(pos)}" size="0.008" '
                'contype="0" conaffinity="0" group="1" mass="0"/>'
            )
        out.append(f"{pad}</body>")
        return out


def world_xml(stairs, n_stairs: int, radius: float, margin: float, contact_attrs: str):
    """The world's geoms: a floor (``stairs`` None), else the treads -1 .. n_stairs + 1 as boxes
    whose contact acts at the paper's tread heights."""
    r = radius
    if stairs is None:
        return [
            f'<geom name="floor" type="plane" size="50 5 0.1" pos="0 0 {-r - 2 * margin:.17g}" '
            f'contype="2" conaffinity="1" {contact_attrs}/>'
        ]
    world = []
    w, h = float(stairs.tread), float(stairs.rise)
    off = float(stairs.foot_offset)  # every foot stands at this offset on its tread
    bottom = min(-h, (n_stairs + 1) * h) - r - 0.5
    for j in range(-1, n_stairs + 2):
        lo = (j - 0.5) * w - off - (2.0 if j == -1 else 0.0)
        hi = (j + 0.5) * w - off + (2.0 if j == n_stairs + 1 else 0.0)
        top = j * h - r - 2 * margin  # margin on the foot and on the tread: the
        # contact acts from 2 margins above the box, i.e. at the paper's tread height
        world.append(
            f'<geom name="tread_{j}" type="box" size="{(hi - lo) / 2:.17g} 1 '
            f'{(top - bottom) / 2:.17g}" pos="{(hi + lo) / 2:.17g} 0 '
            f'{(top + bottom) / 2:.17g}" rgba="0.7 0.7 0.7 1" contype="2" conaffinity="1" '
            f"{contact_attrs}/>"
        )
    return world


def mjcf(
    robot,
    stairs=None,
    n_stairs: int = 10,
    mu: float = 0.69,
    torque_limit: float = 150.0,
    contact: dict | None = None,
) -> str:
    """MJCF text of ``robot`` (a :class:`rabbit_pin.Biped`) on a flight of ``n_stairs`` stairs.

    ``stairs`` is a :class:`rabbit_pin.Stairs` (None: no stairs, only a floor at z = -r).
    """
    c = {**CONTACT, **(contact or {})}
    r = float(c["foot_radius"])
    margin = float(c["margin"])
    model = robot.model
    if list(model.names[1:4]) != ["base_x", "base_z", "base_pitch"]:
        raise InvalidArgumentError("expected a Biped model with base_x, base_z, base_pitch")
    contact_attrs = (
        f'condim="{c["condim"]}" friction="{mu:.17g} 0.005 0.0001" margin="{margin:.17g}" '
        f'solref="{numbers(c["solref"])}" solimp="{numbers(c["solimp"])}"'
    )
    world = world_xml(stairs, n_stairs, r, margin, contact_attrs)
    act = "\n    ".join(
        f'<motor name="{model.names[j]}" joint="{model.names[j]}" gear="1" ctrllimited="true" '
        f'ctrlrange="{-torque_limit:.17g} {torque_limit:.17g}"/>'
        for j in range(4, model.njoints)
    )
    tree = "\n".join(BodyTree(robot, r, contact_attrs).body(3, 2))
    return f"""<mujoco model="{model.name}">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{c["timestep"]:.17g}" gravity="0 0 -9.81" integrator="{c["integrator"]}"
          cone="{c["cone"]}" impratio="{c["impratio"]:.17g}"/>
  <worldbody>
    {chr(10).join("    " + x for x in world).strip()}
{tree}
  </worldbody>
  <actuator>
    {act}
  </actuator>
</mujoco>
"""


class MujocoBiped:
    """A compiled MuJoCo model of a :class:`rabbit_pin.Biped`, in Pinocchio's coordinates."""

    def __init__(
        self,
        robot,
        stairs=None,
        n_stairs: int = 10,
        mu: float = 0.69,
        torque_limit: float = 150.0,
        contact: dict | None = None,
    ) -> None:
        mj = require_mujoco()
        self.robot = robot
        self.contact = {**CONTACT, **(contact or {})}
        self.xml = mjcf(robot, stairs, n_stairs, mu, torque_limit, contact)
        self.m = mj.MjModel.from_xml_string(self.xml)
        self.d = mj.MjData(self.m)
        pm = robot.model
        nv = pm.nv
        # Pinocchio index -> MuJoCo qpos / dof index, by joint name
        self.qadr = np.empty(nv, dtype=int)
        self.vadr = np.empty(nv, dtype=int)
        for jid in range(1, pm.njoints):
            mjid = mj.mj_name2id(self.m, mj.mjtObj.mjOBJ_JOINT, pm.names[jid])
            self.qadr[pm.idx_qs[jid]] = self.m.jnt_qposadr[mjid]
            self.vadr[pm.idx_vs[jid]] = self.m.jnt_dofadr[mjid]
        self.actuated = np.array([pm.idx_vs[j] for j in range(4, pm.njoints)])
        self.foot_geom, self.foot_site, self.foot_body = {}, {}, {}
        for leg in robot.legs:
            self.foot_geom[leg] = mj.mj_name2id(self.m, mj.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
            self.foot_site[leg] = mj.mj_name2id(self.m, mj.mjtObj.mjOBJ_SITE, f"{leg}_foot")
            self.foot_body[leg] = int(self.m.site_bodyid[self.foot_site[leg]])
        self._M = np.zeros((self.m.nv, self.m.nv))
        self._jp = np.zeros((3, self.m.nv))

    # -------------------------------------------------------------- state, Pinocchio order
    def set_state(self, q_pin, v_pin) -> None:
        self.d.qpos[self.qadr] = q_pin
        self.d.qvel[self.vadr] = v_pin

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.d.qpos[self.qadr].copy(), self.d.qvel[self.vadr].copy()

    def forward(self) -> None:
        mujoco.mj_forward(self.m, self.d)

    def mass_matrix(self) -> np.ndarray:
        """mj_fullM, in Pinocchio's order (after a forward pass or mj_step1)."""
        mujoco.mj_fullM(self.m, self.d, self._M)
        return self._M[np.ix_(self.vadr, self.vadr)]

    def bias(self) -> np.ndarray:
        """qfrc_bias = C(q, v) v + g(q), Pinocchio's order."""
        return self.d.qfrc_bias[self.vadr].copy()

    def foot(self, leg: str) -> np.ndarray:
        """World (x, z) of the foot sphere's centre."""
        p = self.d.site_xpos[self.foot_site[leg]]
        return np.array([p[0], p[2]])

    def foot_jacobian(self, leg: str) -> tuple[np.ndarray, np.ndarray]:
        """(2, nv) x-z Jacobian of the foot centre and Jdot v (2,), Pinocchio's order."""
        site = self.foot_site[leg]
        point = self.d.site_xpos[site].copy()
        mujoco.mj_jac(self.m, self.d, self._jp, None, point, self.foot_body[leg])
        J = self._jp[[0, 2]][:, self.vadr].copy()
        mujoco.mj_jacDot(self.m, self.d, self._jp, None, point, self.foot_body[leg])
        Jd = self._jp[[0, 2]]
        return J, Jd @ self.d.qvel

    def contact_forces(self) -> dict[str, tuple[np.ndarray, int, list[str]]]:
        """Per foot: total world (F_x, F_z) of the stairs on it, contacts, touched geoms."""
        out = {leg: [np.zeros(2), 0, []] for leg in self.foot_geom}
        f6 = np.zeros(6)
        for i in range(self.d.ncon):
            con = self.d.contact[i]
            for leg, g in self.foot_geom.items():
                if g in (con.geom1, con.geom2):
                    mujoco.mj_contactForce(self.m, self.d, i, f6)
                    fw = con.frame.reshape(3, 3).T @ f6[:3]  # on geom2, world frame
                    if g == con.geom1:
                        fw = -fw
                    other = con.geom2 if g == con.geom1 else con.geom1
                    out[leg][0] += fw[[0, 2]]
                    out[leg][1] += 1
                    out[leg][2].append(mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_GEOM, other))
        return {k: (v[0], v[1], v[2]) for k, v in out.items()}
