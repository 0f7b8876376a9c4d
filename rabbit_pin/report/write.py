"""Writing the report of a folder: one gait's page, or a sweep's gait pages and atlas."""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from pathlib import Path

import rabbit_pin as rp
from rabbit_pin.errors import OutputError, RabbitPinWarning, ReportError, SolutionFileError
from rabbit_pin.outputs import check_output_file, check_replaceable, owned_output
from rabbit_pin.sweep import point_dir

from .atlas import atlas_page, sweep_rows
from .gait import gait_page
from .page import write_page


class Robots:
    """The robot of each solution: ``robot`` if one is given (checked against the solution's
    recorded fingerprint), else the robot the solution records (its own URDF, fingerprint
    checked: :meth:`~rabbit_pin.Solution.load_robot`), loaded once per robot."""

    def __init__(self, robot=None):
        self.given, self.cache = robot, {}

    def __call__(self, sol):
        if self.given is not None:
            note = sol.check_robot(self.given, "the")
            _warn(note)
            return self.given
        rec = sol.robot_model
        key = rec["fingerprint"] if rec is not None else f"name:{sol.robot}"
        if key not in self.cache:
            try:
                robot, note = sol.load_robot()
            except rp.RobotSpecError as exc:
                raise ReportError(
                    f"{exc}; pass the robot: write_report(DIR, robot=load_biped(URDF))"
                ) from None
            _warn(note)
            self.cache[key] = robot
        return self.cache[key]


def _warn(note: str | None) -> None:
    if note:
        warnings.warn(note, RabbitPinWarning, stacklevel=3)


def write_report(directory: str | os.PathLike[str], html=None, robot=None) -> Path:
    """Write the report of a solution directory (or of a sweep directory); returns the page.

    Parameters
    ----------
    directory : path
        A folder with ``solution.json`` (written by climb/descend/walk), or a sweep's folder
        (``rows.jsonl`` / ``atlas.csv``): then one page per point with a saved solution,
        ``DIR/points/<key>/report.html``, and the atlas page linking to them.
    html : path, optional
        The (atlas) page to write; default ``DIR/report.html``.
    robot : Biped, optional
        The robot the solution was solved for; default the robot the solution records (built
        again from its own URDF; a solution older than the fingerprint: the built-in robot it
        names, with a :class:`~rabbit_pin.errors.RabbitPinWarning`).

    Raises
    ------
    ReportError
        No such directory, or the page cannot be written.
    OutputError
        The page would replace a file that rabbit_pin did not write
        (:func:`~rabbit_pin.outputs.check_replaceable`).
    SolutionFileError
        The directory holds no readable solution.
    RobotMismatchError
        ``robot`` is not the robot a solution was solved for (naming both).
    """
    for name, value in (("directory", directory), ("html", html)):
        if not (isinstance(value, (str, os.PathLike)) or (name == "html" and value is None)):
            raise TypeError(f"{name}={value!r}; expected a path")
    if robot is not None and not isinstance(robot, rp.Biped):
        raise TypeError(f"robot={robot!r}; expected a rabbit_pin.Biped or None")
    d = Path(directory)
    if not d.is_dir():
        raise ReportError(
            f"{d}: no such directory; expected a folder with solution.json or a sweep's rows.jsonl"
        )
    out = Path(html) if html is not None else d / "report.html"
    try:  # before the pages are built
        check_output_file(out, "the report")
    except OutputError as exc:
        raise ReportError(str(exc)) from None
    robots = Robots(robot)
    if (d / "rows.jsonl").exists() or (d / "atlas.csv").exists():
        return write_sweep(d, out, robots)
    check_replaceable(out, "report")  # before the page is built
    sol = rp.Solution.load(d)
    page = gait_page(sol, robots(sol))
    with owned_output(out, "report"):
        return write_page(out, page)


def write_sweep(d: Path, out: Path, robots: Robots) -> Path:
    """The gait page of every point of sweep ``d`` with a saved solution, then the atlas ``out``
    (an unreadable solution is a note in the atlas, not an error)."""
    rows = sweep_rows(d)
    links: dict[int, str] = {}
    notes: dict[int, str] = {}
    viewer = None
    try:
        for i, row in enumerate(rows):
            folder = d / point_dir(row)
            if not (folder / "solution.json").exists():
                continue
            try:
                sol = rp.Solution.load(folder)
            except SolutionFileError as exc:  # one bad point does not sink the atlas
                notes[i] = f"(unreadable solution: {exc})"
                continue
            robot = robots(sol)
            if viewer is None or viewer.robot is not robot:
                from rabbit_pin.viewer import Viewer

                if viewer is not None:
                    viewer.close()
                viewer = Viewer(robot)
            page = folder / "report.html"
            back = Path(os.path.relpath(out.parent.resolve() / out.name, folder.resolve()))
            write_page(page, gait_page(sol, robot, viewer, back=back.as_posix()))
            links[i] = Path(os.path.relpath(page.resolve(), out.parent.resolve())).as_posix()
    finally:
        if viewer is not None:
            viewer.close()
    settings = {}
    with contextlib.suppress(OSError, ValueError):
        settings = json.loads((d / "sweep.json").read_text())
    title = f"rabbit_pin atlas: {settings.get('robot', 'robot')}, {len(rows)} points ({d.name})"
    return write_page(out, atlas_page(rows, links, title, notes))
