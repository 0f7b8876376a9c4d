"""MuJoCo as a second engine: the same biped, stairs and controller in a soft-contact simulator.

``pip install 'rabbit-pin[mujoco]'``. Nothing here is used by the rest of the package.

**Model** (:mod:`.model`). :func:`mjcf` writes an MJCF from the loaded Pinocchio model of any
biped the package loads (RABBIT, Bolt, a URDF): one body per Pinocchio joint, at the joint's
placement, with that joint's inertia (mass, COM lever, full 3x3 inertia;
``inertiafromgeom="false"``); the planar base is ``slide x``, ``slide z``, ``hinge y`` in the
torso body (Pinocchio's PX, PZ, RY with identity placements), so the generalized coordinates
are Pinocchio's, in the same order. No damping, armature or joint limits. A sphere of radius
``foot_radius`` (5 mm) is centred at each foot frame, the only collision geometry of the robot;
the treads are boxes whose tops are ``foot_radius`` below the paper's tread height, so a sphere
resting on a tread has its centre at the paper's foot point. The flight has ``n_stairs``
stairs of the solution's tread and rise, tread 0 under the first stance foot (its middle at
the world origin) and one tread behind. :class:`MujocoBiped` is the compiled model, read and
written in Pinocchio's coordinates.

**Contact** (:data:`CONTACT`): timestep 0.2 ms, Euler integrator, elliptic friction cone with
``condim=3`` (sliding friction only: the point foot transmits no torque), friction mu = the
solution's ``limits.mu`` on feet and stairs, ``impratio=10`` (stiffer friction, less creep),
``solref = (0.002, 1)`` (2 ms time constant = 10 timesteps, critically damped; 4 ms let the
landing foot skid ~2 mm per impact), ``solimp = (0.95, 0.99, 0.001)``, a contact margin of
1 mm on feet and treads (MuJoCo adds the two: the boxes are lowered by 2 mm more, so the
contact still acts at the paper's tread height).

**Controller** (:mod:`.controller`): the family of :class:`rabbit_pin.simulate.Simulator`,
input-output linearization of the saved reference (time ``q_a*(t)`` or virtual constraints
``h(theta)``, :class:`rabbit_pin.simulate.Reference`) with PD gains omega^2, 2 omega, built
from MuJoCo's own quantities: the mass matrix (``mj_fullM``), ``qfrc_bias``, and the stance
foot's Jacobian (``mj_jac``) and its derivative (``mj_jacDot``), which pin the stance foot in
the controller's model:

    M a + c = B tau + J^T lambda,   J a + Jdot v = 0,   y'' = L A^-1 a_theta + extra = v_cmd

solved for the four joint torques, then clipped at the torque limit (the actuators'
``ctrlrange``). The stance switches when the swing sphere first touches the stairs after
``ARM_FRACTION`` of the nominal step; MuJoCo resolves the impact itself.

**Per step** (:mod:`.steps`, :class:`MujocoStepReport`): duration, landing offset on the
tread, friction needed and min F_z of the stance contact (after a 10 ms impact window), the
impact's friction ratio in that window, stance-foot slide (rolling of the sphere removed) in
that window and after it, sinking, scuffs, fraction of control steps with a torque at the
limit; ``ending`` is "touchdown", "flight" (no stance force for 3 ms), "slip" (stance foot
slid more than 5 mm, while landing or after) or "no-touchdown". :func:`step_table` is the
per-step table.

**Run** (:mod:`.run`): :func:`simulate_mujoco` returns reports, samples and extra in the
format of :func:`rabbit_pin.simulate.write_simulation`, so ``rabbit-pin view DIR --simulation``
replays it; it prints nothing. :func:`run_cli` (:mod:`.cli`) is ``rabbit-pin simulate DIR
--engine mujoco``: it prints the table and writes ``simulation.json``.
"""

from __future__ import annotations

from .cli import run_cli
from .controller import MujocoController
from .model import CONTACT, MISSING, MujocoBiped, mjcf, require_mujoco
from .run import MujocoSimulator, simulate_mujoco
from .steps import (
    FLIGHT_TIME,
    FORCE_WINDOW,
    IMPACT_WINDOW,
    SAMPLE_EVERY,
    SLIP_DISTANCE,
    MujocoStepReport,
    StepMonitor,
    step_table,
)

__all__ = [
    "CONTACT",
    "FLIGHT_TIME",
    "FORCE_WINDOW",
    "IMPACT_WINDOW",
    "MISSING",
    "SAMPLE_EVERY",
    "SLIP_DISTANCE",
    "MujocoBiped",
    "MujocoController",
    "MujocoSimulator",
    "MujocoStepReport",
    "StepMonitor",
    "mjcf",
    "require_mujoco",
    "run_cli",
    "simulate_mujoco",
    "step_table",
]
