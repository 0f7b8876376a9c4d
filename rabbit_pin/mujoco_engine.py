"""MuJoCo as a second engine: the same biped, stairs and controller in a soft-contact simulator.

``pip install 'rabbit-pin[mujoco]'``. Nothing here is used by the rest of the package.

**Model.** :func:`mjcf` writes an MJCF from the loaded Pinocchio model of any biped the package
loads (RABBIT, Bolt, a URDF): one body per Pinocchio joint, at the joint's placement, with that
joint's inertia (mass, COM lever, full 3x3 inertia; ``inertiafromgeom="false"``); the planar
base is ``slide x``, ``slide z``, ``hinge y`` in the torso body (Pinocchio's PX, PZ, RY with
identity placements), so the generalized coordinates are Pinocchio's, in the same order.
No damping, armature or joint limits. A sphere of radius ``foot_radius`` (5 mm) is centred at
each foot frame, the only collision geometry of the robot; the treads are boxes whose tops are
``foot_radius`` below the paper's tread height, so a sphere resting on a tread has its centre at
the paper's foot point. The flight has ``n_stairs`` stairs of the solution's tread and rise,
tread 0 under the first stance foot (its middle at the world origin) and one tread behind.

**Contact** (:data:`CONTACT`): timestep 0.2 ms, Euler integrator, elliptic friction cone with
``condim=3`` (sliding friction only: the point foot transmits no torque), friction mu = the
solution's ``limits.mu`` on feet and stairs, ``impratio=10`` (stiffer friction, less creep),
``solref = (0.002, 1)`` (2 ms time constant = 10 timesteps, critically damped; 4 ms let the
landing foot skid ~2 mm per impact), ``solimp = (0.95, 0.99,
0.001)``, a contact margin of 1 mm on feet and treads (MuJoCo adds the two: the boxes are
lowered by 2 mm more, so the contact still acts at the paper's tread height).

**Controller**: the family of :class:`rabbit_pin.simulate.Simulator`, input-output
linearization of the saved reference (time ``q_a*(t)`` or virtual constraints ``h(theta)``,
:class:`rabbit_pin.simulate.Reference`) with PD gains omega^2, 2 omega, built from MuJoCo's own
quantities: the mass matrix (``mj_fullM``), ``qfrc_bias``, and the stance foot's Jacobian
(``mj_jac``) and its derivative (``mj_jacDot``), which pin the stance foot in the controller's
model:

    M a + c = B tau + J^T lambda,   J a + Jdot v = 0,   y'' = L A^-1 a_theta + extra = v_cmd

solved for the four joint torques, then clipped at the torque limit (the actuators'
``ctrlrange``). The stance switches when the swing sphere first touches the stairs after
``ARM_FRACTION`` of the nominal step; MuJoCo resolves the impact itself.

**Per step** (:class:`MujocoStepReport`): duration, landing offset on the tread, friction
needed and min F_z of the stance contact (after a 10 ms impact window), the impact's
friction ratio in that window, stance-foot slide (rolling of the sphere removed) in that
window and after it, sinking,
scuffs, fraction of control steps with a torque at the limit; ``ending`` is "touchdown",
"flight" (no stance force for 3 ms), "slip" (stance foot slid more than 5 mm, while landing
or after) or
"no-touchdown". :func:`simulate_mujoco` returns reports, samples and extra in the format of
:func:`rabbit_pin.simulate.write_simulation`, so ``rabbit-pin view DIR --simulation`` replays
it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

import rabbit_pin as rp
from rabbit_pin.simulate import ARM_FRACTION, DEFAULT_OMEGA, MAX_STEP_FACTOR, Reference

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
#: After a touch-down, contact forces within this window are the impact's [s].
IMPACT_WINDOW = 0.010
#: The stance contact is lost (flight) when its force stays 0 this long [s].
FLIGHT_TIME = 0.003
#: The stance foot slipped when it slid more than this after the impact window [m].
SLIP_DISTANCE = 0.005
#: Stance forces are averaged over this many physics steps (5 ms) for the friction needed and
#: min F_z: a loaded soft contact chatters (its force is 0 at about 15 % of the Euler steps, in
#: runs of at most ~1 ms, the foot moving by ~1e-7 m), whatever solref/solimp.
FORCE_WINDOW = 25
#: Samples written for the viewer, every this many physics steps.
SAMPLE_EVERY = 25

MISSING = "MuJoCo is not installed: pip install 'rabbit-pin[mujoco]'"


def require_mujoco():
    if mujoco is None:
        raise rp.RabbitPinError(MISSING)
    return mujoco


def _f(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.zeros(4)
    require_mujoco().mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _joint_xml(model, jid: int) -> str:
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
        raise rp.InvalidArgumentError(
            f"joint {model.names[jid]!r} is a {kind}; the MuJoCo export takes 1-dof revolute "
            "and prismatic joints"
        )
    return f'<joint name="{model.names[jid]}" type="{typ}" axis="{_f(axis)}"/>'


def _inertial_xml(model, jid: int) -> str:
    Y = model.inertias[jid]
    m = max(float(Y.mass), 1e-12)
    I = np.array(Y.inertia)  # noqa: E741 - about the COM, joint frame
    full = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    return f'<inertial pos="{_f(Y.lever)}" mass="{m:.17g}" fullinertia="{_f(full)}"/>'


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
        raise rp.InvalidArgumentError("expected a Biped model with base_x, base_z, base_pitch")
    feet = {}
    for leg in robot.legs.values():
        fr = model.frames[model.getFrameId(leg.foot_frame)]
        feet.setdefault(int(fr.parentJoint), []).append((leg.name, fr.placement.translation))
    children: dict[int, list[int]] = {}
    for jid in range(4, model.njoints):
        children.setdefault(int(model.parents[jid]), []).append(jid)
    contact_attrs = (
        f'condim="{c["condim"]}" friction="{mu:.17g} 0.005 0.0001" margin="{margin:.17g}" '
        f'solref="{_f(c["solref"])}" solimp="{_f(c["solimp"])}"'
    )
    actuated = [j for j in range(4, model.njoints)]

    def body(jid: int, depth: int) -> list[str]:
        pad = "  " * depth
        if jid == 3:
            P = model.jointPlacements[1] * model.jointPlacements[2] * model.jointPlacements[3]
            joints = [_joint_xml(model, j) for j in (1, 2, 3)]
        else:
            P = model.jointPlacements[jid]
            joints = [_joint_xml(model, jid)]
        name = "torso" if jid == 3 else model.names[jid] + "_link"
        out = [
            f'{pad}<body name="{name}" pos="{_f(P.translation)}" quat="{_f(_quat(P.rotation))}">'
        ]
        out += [f"{pad}  {x}" for x in joints]
        out.append(f"{pad}  {_inertial_xml(model, jid)}")
        for leg, pos in feet.get(jid, []):
            out.append(
                f'{pad}  <geom name="{leg}_foot" type="sphere" size="{r:.17g}" pos="{_f(pos)}" '
                f'contype="1" conaffinity="2" {contact_attrs}/>'
            )
            out.append(f'{pad}  <site name="{leg}_foot" pos="{_f(pos)}" size="{r:.17g}"/>')
        for child in children.get(jid, []):
            cp = model.jointPlacements[child].translation
            if np.linalg.norm(cp) > 1e-9:  # a visual-only link to the child joint
                out.append(
                    f'{pad}  <geom type="capsule" fromto="0 0 0 {_f(cp)}" size="0.01" '
                    'contype="0" conaffinity="0" group="1" mass="0"/>'
                )
            out += body(child, depth + 1)
        for _leg, pos in feet.get(jid, []):
            out.append(
                f'{pad}  <geom type="capsule" fromto="0 0 0 {_f(pos)}" size="0.008" '
                'contype="0" conaffinity="0" group="1" mass="0"/>'
            )
        out.append(f"{pad}</body>")
        return out

    world = []
    if stairs is None:
        world.append(
            f'<geom name="floor" type="plane" size="50 5 0.1" pos="0 0 {-r - 2 * margin:.17g}" '
            f'contype="2" conaffinity="1" {contact_attrs}/>'
        )
    else:
        w, h = float(stairs.tread), float(stairs.rise)
        bottom = min(-h, (n_stairs + 1) * h) - r - 0.5
        for j in range(-1, n_stairs + 2):
            lo = (j - 0.5) * w - (2.0 if j == -1 else 0.0)
            hi = (j + 0.5) * w + (2.0 if j == n_stairs + 1 else 0.0)
            top = j * h - r - 2 * margin  # margin on the foot and on the tread: the
            # contact acts from 2 margins above the box, i.e. at the paper's tread height
            world.append(
                f'<geom name="tread_{j}" type="box" size="{(hi - lo) / 2:.17g} 1 '
                f'{(top - bottom) / 2:.17g}" pos="{(hi + lo) / 2:.17g} 0 '
                f'{(top + bottom) / 2:.17g}" rgba="0.7 0.7 0.7 1" contype="2" conaffinity="1" '
                f"{contact_attrs}/>"
            )
    act = "\n    ".join(
        f'<motor name="{model.names[j]}" joint="{model.names[j]}" gear="1" ctrllimited="true" '
        f'ctrlrange="{-torque_limit:.17g} {torque_limit:.17g}"/>'
        for j in actuated
    )
    tree = "\n".join(body(3, 2))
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


@dataclass
class MujocoStepReport:
    """One step in MuJoCo (see the module docstring)."""

    step: int
    stance: str
    touchdown: bool = False
    ending: str = "no-touchdown"
    start_time: float = float("nan")
    duration: float = float("nan")
    end_time: float = float("nan")
    end_state: list = field(default_factory=list)
    #: world (x, z) of the landing foot's centre, and relative to the middle of tread k + 1
    touchdown_position: list = field(default_factory=lambda: [float("nan")] * 2)
    landing_offset: list = field(default_factory=lambda: [float("nan")] * 2)
    landing_geom: str = ""
    max_tracking_error: float = float("nan")
    max_torque: float = float("nan")
    saturated_fraction: float = float("nan")
    max_friction: float = float("nan")
    min_fz: float = float("nan")
    impact_friction: float = float("nan")
    #: slide of the stance contact point (rolling removed) during the impact window, after it
    impact_slide: float = 0.0
    stance_slide: float = float("nan")
    stance_sink: float = float("nan")
    min_clearance: float = float("nan")
    scuffs: int = 0

    @property
    def ok(self) -> bool:
        return self.ending == "touchdown" and self.scuffs == 0


class MujocoSimulator:
    """The closed loop of :class:`rabbit_pin.Simulator`, in MuJoCo."""

    def __init__(
        self,
        robot,
        sol,
        stairs: int = 10,
        omega: float = DEFAULT_OMEGA,
        torque_limit: float | None = None,
        contact: dict | None = None,
    ) -> None:
        if not omega > 0:
            raise rp.InvalidArgumentError(f"omega={omega}; expected a positive bandwidth [rad/s]")
        if stairs < 1:
            raise rp.InvalidArgumentError(f"stairs={stairs}; expected at least 1")
        self.robot, self.sol = robot, sol
        self.ref = Reference(sol)
        self.stairs = sol.problem.stairs
        self.n_stairs = int(stairs)
        self.mu = float(sol.problem.limits.mu)
        self.limit = float(sol.problem.limits.torque if torque_limit is None else torque_limit)
        self.kp, self.kd = omega**2, 2.0 * omega
        self.omega = float(omega)
        self.mj = MujocoBiped(robot, self.stairs, self.n_stairs + 1, self.mu, self.limit, contact)
        nv = robot.model.nv
        self.B = np.zeros((nv, len(self.mj.actuated)))
        self.B[self.mj.actuated, np.arange(len(self.mj.actuated))] = 1.0

    def control(self, t: float, stance: str):
        """Joint torques (saturated, raw) and the tracking error, at the current state."""
        mjb, robot = self.mj, self.robot
        sm = robot.stance_map(stance)
        qp, vp = mjb.state()
        q = sm.A_inv @ (qp[2:] - sm.theta0)
        dq = sm.A_inv @ vp[2:]
        y, dy, L, extra = self.ref.outputs(t, q, dq)
        M, c = mjb.mass_matrix(), mjb.bias()
        J, jdv = mjb.foot_jacobian(stance)
        nv = len(c)
        K = np.zeros((nv + 2, nv + 2))
        K[:nv, :nv], K[:nv, nv:], K[nv:, :nv] = M, -J.T, J
        rhs = np.zeros((nv + 2, 1 + self.B.shape[1]))
        rhs[:nv, 0], rhs[nv:, 0] = -c, -jdv
        rhs[:nv, 1:] = self.B
        sol = np.linalg.solve(K, rhs)
        P = L @ sm.A_inv
        a0, G = sol[2:nv, 0], sol[2:nv, 1:]
        v_cmd = -self.kp * y - self.kd * dy
        tau = np.linalg.solve(P @ G, v_cmd - extra - P @ a0)
        return np.clip(tau, -self.limit, self.limit), tau, float(np.abs(y).max()), q

    def run(self, dq_push=None):
        """Climb from the solution's start (plus ``dq_push`` on dq): reports, samples, extra."""
        mj = require_mujoco()
        robot, mjb, T = self.robot, self.mj, self.ref.T
        stance = self.sol.problem.stance
        q0 = np.array(self.sol.q[0], dtype=float)
        dq0 = np.array(self.sol.dq[0], dtype=float)
        if dq_push is not None:
            dq0 = dq0 + np.asarray(dq_push, dtype=float)
        mj.mj_resetData(mjb.m, mjb.d)
        mjb.set_state(robot.configuration(q0, stance), robot.velocity(q0, dq0, stance))
        mj.mj_forward(mjb.m, mjb.d)
        dt = mjb.m.opt.timestep
        r = mjb.contact["foot_radius"]
        w, h = self.stairs.tread, self.stairs.rise
        reports, samples = [], []
        t_world, k = 0.0, 0
        while k < self.n_stairs:
            swing = "right" if stance == "left" else "left"
            rep = MujocoStepReport(step=k, stance=stance, start_time=t_world)
            anchor = mjb.foot(stance)
            tread_mid = np.array([(k + 1) * w, (k + 1) * h])
            ts, qs, errs, taus, sat = [], [], [], [], 0
            fz_min, fric, imp = np.inf, 0.0, np.zeros(2)
            slide, sink, lost, n, settled = 0.0, 0.0, 0.0, 0, anchor[0]
            sm = robot.stance_map(stance)
            phi0 = None
            swing_free, clears = False, []
            window, acc, window_ok = deque(), np.zeros(2), True
            ending, t = None, 0.0
            while ending is None:
                mj.mj_step1(mjb.m, mjb.d)  # kinematics, M and bias at time t
                tau, raw, err, q = self.control(t, stance)
                foot = mjb.foot(stance)
                mjb.d.ctrl[:] = tau
                mj.mj_step2(mjb.m, mjb.d)  # contact forces at time t, then the state at t + dt
                forces = mjb.contact_forces()
                if n % SAMPLE_EVERY == 0:
                    ts.append(t_world + t)
                    qs.append(q.tolist())
                errs.append(err)
                taus.append(np.abs(tau).max())
                sat += bool(np.abs(raw).max() > self.limit * (1.0 + 1e-3))
                F, ncon, _ = forces[stance]
                window_ok = forces[swing][1] == 0
                if phi0 is None:
                    phi0 = q[0]
                # slide of the contact point: the centre's motion minus the sphere's rolling
                rolled = foot[0] - r * (q[0] - phi0)
                sink = max(sink, anchor[1] - foot[1])
                if t < IMPACT_WINDOW:
                    imp += F * dt
                    settled = rolled
                    rep.impact_slide = float(abs(rolled - anchor[0]))
                else:
                    slide = max(slide, abs(rolled - settled))
                    lost = lost + dt if F[1] <= 0.0 else 0.0
                    acc += F
                    if len(window) == FORCE_WINDOW:
                        acc -= window.popleft()
                    window.append(F.copy())
                    if len(window) == FORCE_WINDOW and window_ok:
                        Fa = acc / FORCE_WINDOW
                        fz_min = min(fz_min, Fa[1])
                        if Fa[1] > 1.0:
                            fric = max(fric, abs(Fa[0]) / Fa[1])
                Fs, nsw, geoms = forces[swing]
                if nsw == 0:
                    swing_free = True
                elif t >= ARM_FRACTION * T:
                    ending = "touchdown"
                    rep.landing_geom = geoms[0]
                elif swing_free:
                    rep.scuffs += 1  # the swing foot struck the stairs before it was armed
                    swing_free = False
                if t > 0.1 * T and n % SAMPLE_EVERY == 0:
                    pts = robot.points(q, stance)
                    shift = anchor - np.array([k * w, k * h])
                    a, b = pts["swing_foot"] + shift, pts["swing_knee"] + shift
                    clears.append((t, float(self.stairs.segment_clearance(a, b))))
                t += dt
                n += 1
                if ending is None:
                    if lost >= FLIGHT_TIME:
                        ending = "flight"
                    elif max(slide, rep.impact_slide) > SLIP_DISTANCE:
                        ending = "slip"  # (while landing, the impact's impulse left the cone)
                    elif t > MAX_STEP_FACTOR * T:
                        ending = "no-touchdown"
            qp, vp = mjb.state()
            rep.ending, rep.touchdown = ending, ending == "touchdown"
            rep.end_time = t_world + t
            rep.duration = t
            q = sm.A_inv @ (qp[2:] - sm.theta0)
            rep.end_state = [float(v) for v in np.concatenate((qp, vp))]
            ts.append(t_world + t)
            qs.append(q.tolist())
            rep.max_tracking_error = float(max(errs))
            rep.max_torque = float(max(taus))
            rep.saturated_fraction = sat / max(len(taus), 1)
            rep.max_friction = float(fric)
            rep.min_fz = float(fz_min) if np.isfinite(fz_min) else float("nan")
            rep.impact_friction = float(abs(imp[0]) / imp[1]) if imp[1] > 0 else float("inf")
            rep.stance_slide = float(slide)
            rep.stance_sink = float(sink)
            inner = [c for tc, c in clears if tc < t - 0.02 * T]  # as in Simulator
            clear_min = min(inner) if inner else float("nan")
            rep.min_clearance = float(clear_min)
            if clear_min < -1e-3:
                rep.scuffs += 1
            if rep.touchdown:
                new = mjb.foot(swing)
                rep.touchdown_position = [float(new[0]), float(new[1])]
                rep.landing_offset = [float(new[0] - tread_mid[0]), float(new[1] - tread_mid[1])]
            reports.append(rep)
            samples.append({"t": ts, "q": qs, "stance": stance, "foot": anchor.tolist()})
            if not rep.ok:
                break
            t_world += t
            stance, k = swing, k + 1
        climbed = sum(r.touchdown for r in reports)
        extra = {
            "engine": "mujoco",
            "mujoco_version": mj.__version__,
            "contact": {**mjb.contact, "mu": self.mu},
            "omega": self.omega,
            "push": None if dq_push is None else [float(v) for v in np.ravel(dq_push)],
            "climbed": climbed,
            "clean": climbed == self.n_stairs and all(r.ok for r in reports),
        }
        return reports, samples, extra


def simulate_mujoco(
    robot,
    solution,
    stairs: int = 10,
    push=None,
    omega: float = DEFAULT_OMEGA,
    torque_limit: float | None = None,
    contact: dict | None = None,
):
    """Climb ``stairs`` stairs in MuJoCo tracking ``solution``: (reports, samples, extra).

    ``push`` is added to the solution's initial dq: a (5,) array, or a float on dq1 alone.
    Write the result with :func:`rabbit_pin.simulate.write_simulation`.
    """
    if push is not None and np.ndim(push) == 0:
        push = np.array([float(push), 0.0, 0.0, 0.0, 0.0])
    sim = MujocoSimulator(robot, solution, stairs, omega, torque_limit, contact)
    return sim.run(push)


def step_table(reports) -> str:
    """The per-step table of a MuJoCo run."""
    head = (
        f"{'step':>4} {'ok':>3} {'ending':>12} {'T [s]':>7} {'land dx,dz [mm]':>16} "
        f"{'mu req':>7} {'min Fz':>7} {'imp mu':>7} {'skid mm':>7} {'slide mm':>8} {'sink mm':>7} "
        f"{'clear':>7} {'scuff':>5} {'sat %':>6}"
    )
    lines = [head]
    for r in reports:
        dx, dz = (1e3 * np.array(r.landing_offset)).tolist()
        lines.append(
            f"{r.step:>4} {'yes' if r.ok else 'no':>3} {r.ending:>12} {r.duration:7.4f} "
            f"{dx:7.1f},{dz:7.1f}  {r.max_friction:7.3f} {r.min_fz:7.1f} "
            f"{r.impact_friction:7.3f} {1e3 * r.impact_slide:7.2f} {1e3 * r.stance_slide:8.2f} "
            f"{1e3 * r.stance_sink:7.2f} "
            f"{r.min_clearance:7.4f} {r.scuffs:>5} {100 * r.saturated_fraction:6.1f}"
        )
    return "\n".join(lines)


def run_cli(args, robot, sol) -> int:
    """``rabbit-pin simulate DIR --engine mujoco``: the table, simulation.json, exit 0 or 2."""
    import sys
    from pathlib import Path

    from rabbit_pin.simulate import write_simulation

    mj = require_mujoco()
    print(
        f"rabbit-pin simulate: {args.dir} in MuJoCo {mj.__version__}, {args.stairs} stairs, push "
        f"{args.perturb:g} rad/s, bandwidth {args.omega:g} rad/s",
        flush=True,
    )
    reports, samples, extra = simulate_mujoco(
        robot, sol, stairs=args.stairs, push=args.perturb, omega=args.omega
    )
    print(step_table(reports))
    extra = {**extra, "solution": str(Path(args.dir).resolve()), "push": args.perturb}
    path = write_simulation(args.output or args.dir, robot.model.name, reports, samples, extra)
    print(f"wrote {path}")
    if not extra["clean"]:
        bad = reports[-1]
        print(
            f"rabbit-pin simulate: the MuJoCo climb was not clean: step {bad.step} ended in "
            f"{bad.ending} at t = {bad.end_time:.4f} s"
            + (f" with {bad.scuffs} scuff(s)" if bad.scuffs else ""),
            file=sys.stderr,
        )
        return 2
    print(f"rabbit-pin simulate: climbed {extra['climbed']} stairs in MuJoCo")
    return 0


__all__ = [
    "CONTACT",
    "MujocoBiped",
    "MujocoSimulator",
    "MujocoStepReport",
    "mjcf",
    "run_cli",
    "simulate_mujoco",
    "step_table",
]
