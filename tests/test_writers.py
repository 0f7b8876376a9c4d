"""Every writer made to fail halfway (issue #30): with the disk full after half of a file's
bytes, each writer of the package (solution.json, simulation.json, the figures, the sweep's
atlas.csv, atlas.png and point files, the report page, the offline replay, the CLI's run
directory) raises or reports the failure, and the folder holds exactly what it held before:
the earlier file byte for byte, no half-written file, no temporary file left behind."""

from __future__ import annotations

import builtins
import dataclasses
import errno
import io
import os
from pathlib import Path

import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main

GOLDEN = Path(__file__).resolve().parent / "golden"


class HalfWriter:
    """A file object whose first write writes half its data, then fails as a full disk
    would; every later write fails too."""

    def __init__(self, fh) -> None:
        self._fh = fh

    def write(self, data):
        half = len(data) // 2
        if half:
            self._fh.write(data[:half])
            self._fh.flush()
        raise OSError(errno.ENOSPC, "No space left on device (a test's full disk)")

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __iter__(self):
        return iter(self._fh)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()
        return False


class FullDisk:
    """While ``on``, every file opened for writing under ``root`` is a :class:`HalfWriter`
    (``open``, ``io.open``, ``Path.open``/``write_text``, ``os.fdopen`` and the libraries
    that use them: matplotlib, PIL, json)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, root: Path) -> None:
        self.root, self.on, self.hits = root.resolve(), False, 0
        real = io.open

        def fake_open(file, mode="r", *args, **kwargs):
            fh = real(file, mode, *args, **kwargs)
            if self.on and any(c in mode for c in "wax+") and self._under_root(file):
                self.hits += 1
                return HalfWriter(fh)
            return fh

        monkeypatch.setattr(builtins, "open", fake_open)
        monkeypatch.setattr(io, "open", fake_open)

    def _under_root(self, file) -> bool:
        path = os.readlink(f"/proc/self/fd/{file}") if isinstance(file, int) else file
        try:
            return Path(os.fspath(path)).resolve().is_relative_to(self.root)
        except (TypeError, OSError):
            return False


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (hidden ones too) and its bytes; a folder's ``.lock`` only by
    its presence: it notes its last holder's pid, which every run rewrites by design."""
    return {
        str(p.relative_to(root)): b"" if p.name == ".lock" else p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def disk(monkeypatch, tmp_path) -> FullDisk:
    return FullDisk(monkeypatch, tmp_path)


@pytest.fixture(scope="module")
def climb() -> rp.Solution:
    return rp.Solution.load(GOLDEN / "climb.json")


def _second(sol: rp.Solution) -> rp.Solution:
    """Another solution to write over the first (its message and cost differ)."""
    return dataclasses.replace(sol, message="the second run", cost=sol.cost + 1.0)


def _fails_and_keeps(disk: FullDisk, root: Path, write, errors=(OSError, rp.RabbitPinError)):
    """``write()`` on a full disk raises one of ``errors`` and leaves ``root`` as it was."""
    before = snapshot(root)
    assert before, "nothing was written before the failure"
    disk.on = True
    with pytest.raises(errors):
        write()
    disk.on = False
    assert disk.hits > 0, "the writer opened no file under the folder"
    after = snapshot(root)
    assert sorted(after) == sorted(before), "files appeared or vanished"
    for name, data in before.items():
        assert after[name] == data, f"{name} changed"


# ---------------------------------------------------------------------- library writers
def test_solution_save(disk, tmp_path, climb):
    climb.save(tmp_path)
    _fails_and_keeps(disk, tmp_path, lambda: _second(climb).save(tmp_path))
    assert rp.Solution.load(tmp_path).message == climb.message


def test_write_simulation(disk, tmp_path):
    from rabbit_pin.simulate import write_simulation

    def write(n):
        return write_simulation(tmp_path, "rabbit", [], [{"t": [0.0] * n}], {"climbed": n})

    write(3)
    _fails_and_keeps(disk, tmp_path, lambda: write(1000))


def test_write_figures(disk, tmp_path, robot, climb):
    from rabbit_pin.plots import write_figures

    write_figures(robot, climb, tmp_path)
    _fails_and_keeps(disk, tmp_path, lambda: write_figures(robot, _second(climb), tmp_path))


def _rows(cost: float) -> list[dict]:
    from rabbit_pin.sweep.atlas import table_columns

    row = {k: 0.0 for k in table_columns()}
    row.update(rise=0.2, tread=0.4, duration=0.5, mu=0.69, success=True, cost=cost, message="m")
    return [row]


def test_sweep_atlas_table(disk, tmp_path):
    from rabbit_pin.sweep import write_table

    write_table(_rows(1.0), tmp_path / "atlas.csv")
    _fails_and_keeps(disk, tmp_path, lambda: write_table(_rows(2.0), tmp_path / "atlas.csv"))


def test_sweep_atlas_map(disk, tmp_path):
    from rabbit_pin.sweep import SweepSpec, plot_atlas

    spec = SweepSpec()
    plot_atlas(spec, _rows(1.0), tmp_path / "atlas.png")
    _fails_and_keeps(disk, tmp_path, lambda: plot_atlas(spec, _rows(5.0), tmp_path / "atlas.png"))


def test_sweep_point_file_is_a_warning_and_keeps_the_earlier_one(disk, tmp_path, capsys, climb):
    """A point's solution.json that cannot be written is a warning (the sweep goes on), and
    the point's earlier file stays whole."""
    from rabbit_pin.sweep.driver import _save_point

    row = {"rise": 0.2, "tread": 0.4, "duration": 0.5, "mu": 0.69}
    _save_point(tmp_path, row, climb.to_dict())
    before = snapshot(tmp_path)
    disk.on = True
    _save_point(tmp_path, row, _second(climb).to_dict())
    disk.on = False
    assert disk.hits > 0 and snapshot(tmp_path) == before
    assert "warning: cannot save" in capsys.readouterr().err


def test_report_page(disk, tmp_path, climb):
    climb.save(tmp_path)
    rp.write_report(tmp_path)
    page = tmp_path / "report.html"
    assert page.exists()
    (tmp_path / "solution.json").write_text(json_of(_second(climb)))
    _fails_and_keeps(disk, tmp_path, lambda: rp.write_report(tmp_path), rp.ReportError)


def json_of(sol: rp.Solution) -> str:
    import json

    return json.dumps(sol.to_dict())


def test_offline_replay(disk, tmp_path, robot, climb):
    path = tmp_path / "replay.html"
    rp.write_replay_html(robot, climb.t, climb.q, "left", 0.2, 0.4, 1, path)
    _fails_and_keeps(
        disk,
        tmp_path,
        lambda: rp.write_replay_html(robot, climb.t, climb.q, "left", 0.2, 0.4, 2, path),
    )


# ---------------------------------------------------------------------- the CLI's run directory
def test_a_run_that_cannot_write_leaves_the_earlier_run_and_says_so_in_one_line(
    disk, tmp_path, capsys
):
    """``rabbit-pin climb`` (a short failing run) into a folder holding an earlier run, with
    the disk full: exit 1, one line naming the failure, no traceback, the folder as it was."""
    from helpers import FAST_FAILURE

    out = tmp_path / "run"
    args = [*FAST_FAILURE, "--no-figures", "--output", str(out)]
    assert main(args) == 2  # the first run, written
    capsys.readouterr()
    before = snapshot(tmp_path)
    disk.on = True
    code = main(args)
    disk.on = False
    err = capsys.readouterr().err
    assert disk.hits > 0
    assert code == 1, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1 and "No space left" in lines[0], err
    assert snapshot(tmp_path) == before
