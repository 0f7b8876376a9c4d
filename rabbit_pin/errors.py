"""Exceptions of rabbit_pin: one base class, one subclass per kind of failure.

Every message names what was wrong (file, element, parameter), the value received and what was
expected, so that the command line can print it as one readable line.
"""

from __future__ import annotations


class RabbitPinError(Exception):
    """Base class of every error raised on purpose by rabbit_pin."""


class InvalidArgumentError(RabbitPinError, ValueError):
    """A function argument has the wrong value or shape (names the argument and the choices)."""


class URDFError(RabbitPinError):
    """A robot description cannot be used; subclasses say why.

    Attributes
    ----------
    path : str
        The URDF file concerned.
    """

    def __init__(self, path: str, message: str) -> None:
        self.path = str(path)
        super().__init__(f"{self.path}: {message}")


class URDFNotFoundError(URDFError, FileNotFoundError):
    """The URDF file does not exist or cannot be read."""


class URDFSyntaxError(URDFError):
    """The file is not well-formed XML or not a URDF ``<robot>``."""


class InvalidMassError(URDFError):
    """A link's mass is missing, not a number, or not positive."""


class InvalidInertiaError(URDFError):
    """A link's inertia tensor is not a number, not positive definite or violates the triangle
    inequality of a physical rigid body."""


class UnsupportedJointError(URDFError):
    """A moving joint is not a revolute joint (prismatic, continuous, floating, planar)."""


class JointAxisError(URDFError):
    """A revolute joint does not rotate about the sagittal-plane normal (+y or -y in the world)."""


class JointLimitError(URDFError):
    """A joint's position, effort or velocity limit is missing or not usable."""


class LegStructureError(URDFError):
    """The kinematic tree is not two legs of hip, knee and foot frame below one torso."""


class RobotSpecError(RabbitPinError):
    """A robot spec (TOML file, built-in name or arguments) is malformed or names nothing usable.

    Attributes
    ----------
    source : str
        The spec file, or the robot name.
    """

    def __init__(self, source: str, message: str) -> None:
        self.source = str(source)
        super().__init__(f"{self.source}: {message}")


class SolutionFileError(RabbitPinError):
    """A solution.json (or simulation.json) is missing, unreadable or not a rabbit_pin file."""


class RobotMismatchError(RabbitPinError, ValueError):
    """A solution (or simulation) meets another robot than the one it was made for: the
    recorded robot fingerprint differs (the message names both robots)."""


class RabbitPinWarning(UserWarning):
    """Something worth one line that does not stop the work (e.g. a file from an older
    rabbit_pin without a robot fingerprint); the CLI prints it as ``warning: ...``."""


class ViewerError(RabbitPinError):
    """The Meshcat server could not be started, or stopped answering."""


class SweepError(RabbitPinError):
    """A sweep cannot run or resume (bad grid, locked or mismatched directory, dead worker)."""


class ReportError(RabbitPinError):
    """A report cannot be written (no solution or sweep in the folder, unwritable output)."""


class OutputError(RabbitPinError):
    """An output path cannot be used: a file where a directory is expected (or the reverse), a
    folder that cannot be created or written, or one another run is writing."""


class SimulationError(RabbitPinError):
    """A closed-loop simulation cannot go on: its integrator exceeded the budget of a step
    (a closed loop too stiff to integrate)."""
