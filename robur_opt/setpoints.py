"""Motor set-points of a solved wingbeat: what ``robur-opt export`` writes and ``OCPSolution.export`` returns.

From one period of the solve's dense series (``t``, joint angles ``q`` and one-wing torques ``tau``, n x 4,
and, for a mechanism-in-the-loop solve, its own crank inputs), resampled uniformly at ``rate_Hz``: the
four motors' angles, speeds, torques, currents and electrical powers (``drive_wingbeat``), repeated over
``periods`` (a revolving crank gains whole turns each period), with the feasibility report.  Refused, by
:class:`SetpointsRefused` naming why: a solve that did not converge or did not verify, and a trajectory the
mechanisms or motors cannot make (``force`` overrides both, except a wingbeat the linkage cannot reach at
all: then there are no motor angles).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.arguments import real_number, whole_number
from robur_opt.errors import UserInputError
from robur_opt.io import FileSet, output_file
from robur_opt.models.linkage import LinkageConfigurationError
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.motor_drive import crank_motion_feasibility, drive_wingbeat, mechanism_motors, turns_per_period
from robur_opt.models.wing_drive import WingDrive
from robur_opt.ocp.answer_status import status_problem
from robur_opt.periodic_signal import resample_periodic

UNITS = {"t_s": "s", "uN_rad": "rad", "uN_rad_s": "rad/s", "uN_N_m": "N m (gearbox output)",
         "uN_current_A": "A", "uN_electrical_W": "W"}


class SetpointsRefused(Exception):
    """The set-points may not be written: ``reason`` says why; ``report`` is the feasibility report (if any);
    ``forceable`` whether ``force`` would write them anyway."""

    def __init__(self, reason: str, report: dict[str, Any] | None = None, forceable: bool = True) -> None:
        super().__init__(reason)
        self.reason, self.report, self.forceable = reason, report, forceable


@dataclass
class Setpoints:
    """The table (``columns``: name -> values, in column order), its sidecar and why it was forced (or None)."""

    columns: dict[str, np.ndarray]
    sidecar: dict[str, Any]
    forced_over: str | None

    @property
    def feasible(self) -> bool:
        return bool(self.sidecar["feasibility"]["feasible"])

    def write(self, path: str | Path) -> tuple[Path, Path]:
        """The CSV at ``path`` and its JSON sidecar beside it, replaced together."""
        with FileSet() as files:
            return self.stage(files, path)

    def stage(self, files: FileSet, path: str | Path) -> tuple[Path, Path]:
        """Stage the CSV at ``path`` and its sidecar in ``files`` (replaced with the rest of that set)."""
        path = Path(path)
        sidecar_path = path.with_suffix(".json")
        names = list(self.columns)
        files.write_csv(path, names, zip(*[self.columns[name] for name in names]))
        files.write_json(sidecar_path, self.sidecar)
        return path, sidecar_path


RATE_RANGE_HZ = (10.0, 100000.0)
"""The set-point rates allowed [Hz]."""
PERIODS_RANGE = (1, 1000)
"""How many periods one export may write."""
MAX_ROWS = 500_000
"""The most rows one export writes (rate x period x periods): about 200 MB of CSV and 1 GB of memory while
it is made; a longer stream is the same period repeated, which the controller can loop."""


def check_setpoint_arguments(rate_Hz: Any, periods: Any, names: tuple[str, str] = ("rate_Hz", "periods")) -> None:
    """Refuse, naming the argument (``names``: how the caller calls them), a rate that is not a finite number
    in :data:`RATE_RANGE_HZ` and a period count that is not a whole number in :data:`PERIODS_RANGE`."""
    real_number(rate_Hz, *RATE_RANGE_HZ, names[0], "Hz")
    whole_number(periods, *PERIODS_RANGE, names[1])


def csv_target(path: Any, argument: str = "path") -> Path:
    """``path`` as where set-points go: a file name ending in ``.csv`` (its JSON sidecar is written beside
    it) in a usable folder (:func:`robur_opt.io.output_file`), or one line naming ``argument``."""
    if not isinstance(path, (str, Path)) or Path(path).suffix.lower() != ".csv":
        shown = path if isinstance(path, (str, Path)) else repr(path)
        raise UserInputError(f"{argument} {shown} must be a file name ending in .csv (the JSON sidecar is written "
                             "beside it with .json)")
    return output_file(path, argument)


def _motor_constants(motor: dict[str, Any]) -> dict[str, Any]:
    """A motor's constants apart from the gearhead (a mechanism solve chooses its own ratio)."""
    return {k: v for k, v in motor.items() if k not in ("gear_ratio", "gear_ratio_range")}


DRIVE_SERIES = ("drive_coordinates", "motor_speed_rad_s", "motor_acceleration_rad_s2")
"""The dense series a mechanism-in-the-loop solve adds (n x 4 each): its own crank inputs and the motors'
exact output speeds and accelerations."""


def motor_setpoints(record: dict[str, Any], series: dict[str, np.ndarray], rate_Hz: float = 1000.0,
                    periods: int = 1, motor: BrushlessMotor | None = None, drive: WingDrive | None = None,
                    force: bool = False, source: str = "", arguments: tuple[str, str] = ("rate_Hz", "periods")
                    ) -> Setpoints:
    """The set-points of a solve (its ``solution.json`` record and dense series); raises
    :class:`SetpointsRefused`.

    Parameters
    ----------
    record: the solve's record (``period_s``, ``converged``, ``verification``; ``drive`` for a mechanism
        solve: its gear ratios and crank modes).
    series: one period of the dense series: ``t`` [s], ``q`` [rad] and ``tau`` [N m] (n x 4 in the flight
        model's order) and, for a mechanism-in-the-loop solve, :data:`DRIVE_SERIES`.
    rate_Hz: set-point rate; periods: periods written; motor, drive: default to the embedded TOML files.
    force: write what the status or the limits would refuse; source: where the solve came from.
    arguments: how the caller names ``rate_Hz`` and ``periods`` in its messages (checked first, by
        :func:`check_setpoint_arguments`, and against :data:`MAX_ROWS`).

    Returns
    -------
    Setpoints: the table, its sidecar, and what ``force`` overrode.

    A mechanism solve's motion is its own (its crank inputs, and its exact motor speeds and accelerations
    interpolated, not differenced) and is checked by the same function as its verification
    (:func:`robur_opt.models.motor_drive.motor_feasibility`) behind the gear ratios it chose.  Any other
    solve goes through the closed-form inverse kinematics and periodic differences, at the motor's ratio.
    """
    check_setpoint_arguments(rate_Hz, periods, arguments)
    period = float(record["period_s"])
    n = max(8, int(round(period * rate_Hz)))
    if n * periods > MAX_ROWS:
        raise UserInputError(f"{arguments[0]}={rate_Hz:g} Hz over {arguments[1]}={periods} periods of "
                             f"{period:.3g} s is {n * periods:,} rows; at most {MAX_ROWS:,} are written at once "
                             "(lower the rate or the periods: the set-points repeat every period)")
    motor = motor or BrushlessMotor.from_config()
    drive = drive or WingDrive.from_config()
    grid = np.arange(n) * period / n
    t = series["t"]
    mechanism = record.get("drive") if isinstance(record.get("drive"), dict) else None
    own_motion = mechanism is not None and all(name in series for name in DRIVE_SERIES)
    if own_motion:
        dimensions = {name: {k: mechanism[name][k] for k in ("a_m", "b_m", "L_m")} for name in ("front", "rear")}
        if (record.get("mechanism_in_the_loop") or {}).get("linkage_lengths_free") is True:
            # the optimiser chose the lengths: the set-points are for a mechanism built to them
            drive = drive.with_lengths([dimensions[name][k] for name in ("front", "rear")
                                        for k in ("a_m", "b_m", "L_m")])
        elif dimensions != {"front": drive.front.as_dict(), "rear": drive.rear.as_dict()}:
            raise SetpointsRefused("the solution was optimised for other mechanism dimensions than "
                                   "mechanism.toml's", forceable=False)
        solved_with = (record.get("mechanism_in_the_loop") or {}).get("motor")
        if isinstance(solved_with, dict) and _motor_constants(solved_with) != _motor_constants(motor.as_dict()):
            raise SetpointsRefused("the solution was optimised for another motor than the one given: its limits "
                                   "were verified for that motor (solve again with --motor)", forceable=False)
    problem = status_problem(record)
    if problem and not force:
        raise SetpointsRefused(f"{source or 'the solve'} holds {problem}")
    tau_grid = resample_periodic(t, series["tau"], grid)
    try:
        if own_motion:
            motors = crank_motion_feasibility(
                drive, mechanism_motors(motor, {name: mechanism[name]["gear_ratio"] for name in ("front", "rear")}),
                grid, period, *(resample_periodic(t, series[name], grid) for name in DRIVE_SERIES), tau_grid,
                {name: mechanism[name]["crank_mode"] for name in ("front", "rear")})
        else:
            motors = drive_wingbeat(drive, motor, grid, resample_periodic(t, series["q"], grid), tau_grid, period)
    except LinkageConfigurationError as error:
        raise SetpointsRefused(f"the mechanisms cannot make this wingbeat ({error}): there are no motor angles "
                               "to write", forceable=False) from None
    if not motors.report["feasible"] and not force:
        raise SetpointsRefused("the trajectory is infeasible for the mechanism or motors", motors.report)
    names = list(motors.columns)
    blocks = []
    for k in range(periods):
        block = {name: motors.columns[name].copy() for name in names}
        block["t_s"] = block["t_s"] + k * period
        for name in names:   # a revolving crank gains whole turns each period
            if name.endswith("_rad"):
                block[name] = block[name] + k * turns_per_period(motors.columns[name])
        blocks.append(block)
    columns = {name: np.concatenate([b[name] for b in blocks]) for name in names}
    forced_over = problem if problem else (None if motors.report["feasible"] else "the motor or linkage limits")
    sidecar = {
        "period_s": period, "frequency_Hz": 1.0 / period, "rate_Hz": n / period, "periods": periods,
        "units": UNITS, "front": drive.front.as_dict(), "rear": drive.rear.as_dict(),
        "bevel_ratio": drive.bevel_ratio, "feasibility": motors.report, "forced": bool(force and forced_over),
        "drive": mechanism if own_motion else {
            name: {"gear_ratio": motor.gear_ratio, **link.as_dict(), "crank_mode": motors.cranks[name].mode}
            for name, link in (("front", drive.front), ("rear", drive.rear))},
        "source": {"solution": source, "status": record.get("status"), "converged": record.get("converged"),
                   "verified": problem is None,
                   "crank_inputs": "the solution's own (mechanism in the loop)"
                   if own_motion else "closed-form inverse kinematics"},
    }
    return Setpoints(columns, sidecar, forced_over)
