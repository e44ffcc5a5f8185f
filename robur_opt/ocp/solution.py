"""A periodic OCP solution decoded into physical trajectories on a dense grid, and its files.

Output contract (``robur-opt solve --out DIR``): ``DIR/solution.json`` with ``status``, ``converged``,
``iterations``, ``build_time_s`` (the transcription's ``problem_build_time_s`` plus the NLP's and the
solver's ``nlp_build_time_s``), ``solve_time_s``, ``speed_m_s``, ``frequency_Hz``, ``mean_power_W``,
``specific_power_W_per_kg``, ``morphology`` (``wing_area_m2``, ``aspect_ratio``), ``seed`` (with its
``specific_power_W_per_kg``), ``verification`` (``passed``, ``periodicity_residual``,
``resimulated_specific_power_W_per_kg``), ``dense_grid_mean_power_W`` (the objective's power, as
``mean_power_W``, by the trapezoidal rule along the dense series), ``dense_grid_mean_joint_power_W``
(``2 sum_j |tau_j qdot_j|`` there: the same in the free-joint modes, the wings' mechanical power with the
mechanism) and more; ``DIR/trajectory.npz`` with ``t`` (one period), ``q``,
``qdot``, ``qddot``, ``tau`` (n x 4, joint order as in the flight model), the body states and the powers;
``DIR/ocp_solution.npz`` the raw collocation values and multipliers (for a warm start); figures.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from robur_opt.arguments import whole_number
from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import N_BODY, FlightModel
from robur_opt.models.power import power_series
from robur_opt.models.vehicle import total_mass
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.modes import FlightMode
from robur_opt.ocp.periodic_flight import PeriodicFlightOCP
from robur_opt.ocp.solve_files import DIGEST_KEY, set_digests
from robur_opt.ocp.answer_status import holds_verified_solution, is_verified
from robur_opt.ocp.solver import NlpResult
from robur_opt.periodic_signal import resample_periodic
from robur_opt.runtime import METIS, prefetch_figure, render_png, solve_provenance
from robur_opt.ocp.structured_nlp import TranscribedProblem

LOG = logging.getLogger(__name__)
MAX_SAMPLES = 1_000_000
"""The most points :meth:`OCPSolution.sample` returns for one period."""


@dataclass
class OCPSolution:
    """A solved (or failed) periodic wingbeat: its decoded values (``beat``), what they mean (``mode``), the
    solver's result, its powers and dense series, and its ``solution.json`` record once recorded."""

    mode: FlightMode
    result: NlpResult
    beat: CollocatedBeat
    mean_power_W: float
    regularisation_W: float
    dense: dict[str, np.ndarray] = field(default_factory=dict)
    record: dict[str, Any] = field(default_factory=dict)   # the solution.json content, once recorded
    problem: TranscribedProblem | None = field(default=None, repr=False)   # the NLP it solves (in this process)

    @property
    def period_s(self) -> float:
        return self.beat.period_s

    @property
    def morphology(self) -> np.ndarray:
        """Wing area [m^2] and aspect ratio."""
        return self.beat.morphology

    @property
    def pitch_rad(self) -> float:
        return self.beat.pitch_rad

    @property
    def design(self) -> dict[str, np.ndarray]:
        """The mode's design values by name (e.g. ``gear_ratios``)."""
        return self.beat.design

    @property
    def sinusoid_genes(self) -> np.ndarray | None:
        """All 12 genes when the joints are sinusoidal, else None."""
        return self.beat.sinusoid_genes

    @property
    def model(self) -> FlightModel:
        return self.mode.model

    @property
    def speed_m_s(self) -> float:
        return self.mode.settings.speed_m_s

    @property
    def verified(self) -> bool:
        """Converged and verified by re-simulation: an answer to act on."""
        return is_verified(self.record)

    def sample(self, points: int = 200) -> dict[str, np.ndarray]:
        """Named series on a uniform grid of ``points`` over one period (end point excluded).

        Parameters
        ----------
        points : int
            Samples over one period, a whole number in [2, :data:`MAX_SAMPLES`].

        Returns
        -------
        dict
            ``t`` [s], ``q``, ``qdot``, ``tau`` (points x 4: rad, rad/s, N m for one wing) and ``power_abs_W``
            (both wings), interpolated from the dense series.
        """
        points = whole_number(points, 2, MAX_SAMPLES, "points")
        tr = self.dense
        t = np.arange(points) * self.period_s / points
        out = {"t": t}
        for name in ("q", "qdot", "tau"):
            out[name] = resample_periodic(tr["t"], tr[name], t)
        out["power_abs_W"] = np.interp(t, tr["t"], tr["power_abs_W"])
        return out

    def export(self, path: str | Path, rate_Hz: float = 1000.0, periods: int = 1, motor: Any = None,
               force: bool = False) -> Path:
        """Motor set-points as ``robur-opt export`` writes them.

        Parameters
        ----------
        path : str or Path
            The CSV file (ending in ``.csv``); its JSON sidecar is written beside it.
        rate_Hz : float
            Set-point rate [Hz], in :data:`robur_opt.setpoints.RATE_RANGE_HZ`.
        periods : int
            Beats written, a whole number in :data:`robur_opt.setpoints.PERIODS_RANGE`.
        motor : BrushlessMotor, str or Path, optional
            The motor to check against, or its TOML file (the embedded ``motor.toml`` when None).
        force : bool
            Write an answer the motors or linkage cannot make, or that did not converge or verify.

        Returns
        -------
        Path
            The CSV path.

        Raises
        ------
        robur_opt.setpoints.SetpointsRefused
            For an answer that may not be acted on, unless ``force``.
        """
        from robur_opt.models.motor import BrushlessMotor
        from robur_opt.setpoints import check_setpoint_arguments, csv_target, motor_setpoints

        check_setpoint_arguments(rate_Hz, periods)
        csv_target(path, "path")
        if isinstance(motor, (str, Path)):
            motor = BrushlessMotor.from_config(motor)
        elif motor is not None and not isinstance(motor, BrushlessMotor):
            raise UserInputError(f"motor={motor!r} must be a BrushlessMotor, a motor TOML file's path, or None")
        setpoints = motor_setpoints(self.record, self.dense, rate_Hz, periods, motor, force=force,
                                    source="in-memory solution")
        return setpoints.write(path)[0]

    @property
    def frequency_hz(self) -> float:
        return 1.0 / self.period_s

    @property
    def total_mass_kg(self) -> float:
        return float(total_mass(self.mode.config, self.morphology[0]))

    @property
    def specific_power_W_per_kg(self) -> float:
        return self.mean_power_W / self.total_mass_kg

    def coordinates(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Q, Qdot, Qddot (n x 7, the flight model's coordinates) at normalised times ``s`` (the mode says how
        they follow from the collocation polynomials)."""
        return self.mode.coordinates(self.beat, np.asarray(s, float))


def decode(ocp: PeriodicFlightOCP, problem: TranscribedProblem, result: NlpResult, dense_per_interval: int = 20
           ) -> OCPSolution:
    """Unpack the decision vector and evaluate torques and powers on a dense grid over one period."""
    mode, col = ocp.mode, ocp.transcription
    N, d = col.intervals, col.degree
    nx, nu, n_int = mode.sizes()
    w = result.w
    integrals = problem.block_values(w, "I").reshape(N, n_int).sum(axis=0)
    period, morphology = float(problem.block_values(w, "T")[0]), problem.block_values(w, "morphology")
    design, genes = mode.decoded_design({name: problem.block_values(w, name) for name in mode.parameters()},
                                        morphology, period)
    beat = CollocatedBeat(col, period, morphology, float(problem.block_values(w, "pitch")[0]),
                          problem.block_values(w, "X0").reshape(N, nx), problem.block_values(w, "Xc").reshape(N, d, nx),
                          problem.block_values(w, "Uc").reshape(N, d, nu), design, genes)
    solution = OCPSolution(mode, result, beat, mean_power_W=float(integrals[0]), regularisation_W=float(integrals[1]),
                           problem=problem)
    s = np.linspace(0.0, 1.0, N * dense_per_interval + 1)
    Q, Qd, Qdd = solution.coordinates(s)
    aero = mode.aero_states(beat, s)
    out = mode.model.inverse_dynamics.map(len(s))(Q=Q.T, Qdot=Qd.T, Qddot=Qdd.T, morphology=morphology,
                                                  parameters=mode.model.parameter_values, aero_state=aero.T)
    reaction, tau, tau_aero = (np.asarray(out[name]) for name in ("body_reaction", "joint_torque", "aero_joint_torque"))
    powers = power_series(tau.T, tau_aero.T, Qd[:, N_BODY:])
    solution.dense = {**mode.extra_series(beat, s, tau.T),
        "t": s * period, "x": Q[:, 0], "z": Q[:, 1], "pitch": Q[:, 2],
        "xdot": Qd[:, 0], "zdot": Qd[:, 1], "pitchdot": Qd[:, 2],
        "q": Q[:, N_BODY:], "qdot": Qd[:, N_BODY:], "qddot": Qdd[:, N_BODY:], "tau": tau.T, "tau_aero": tau_aero.T,
        "power_abs_W": powers["abs"], "power_aero_W": powers["aero"], "power_positive_W": powers["positive"],
        "body_reaction": reaction.T,
        **({"aero_state": aero} if aero.shape[1] else {}),
    }
    return solution


def solution_record(solution: OCPSolution, seed_info: dict[str, Any], verification: dict[str, Any],
                    solver_settings: dict[str, Any]) -> dict[str, Any]:
    """The ``solution.json`` content."""
    r = solution.result
    mode, settings, col = solution.mode, solution.mode.settings, solution.beat.transcription
    tr = solution.dense
    # the objective's power along the dense series (electrical plus wrist for the mechanism), as mean_power_W
    rates = np.column_stack([tr["xdot"], tr["zdot"], tr["pitchdot"], tr["qdot"]])
    objective_power = mode.instantaneous_power(solution.beat, tr["t"] / solution.period_s, rates, tr["tau"],
                                               tr["tau_aero"])
    return {
        "status": r.status, "converged": r.converged, "iterations": r.iterations,
        "build_time_s": r.build_time_s, "solve_time_s": r.solve_time_s,
        "speed_m_s": settings.speed_m_s, "frequency_Hz": solution.frequency_hz, "period_s": solution.period_s,
        "mean_power_W": solution.mean_power_W, "specific_power_W_per_kg": solution.specific_power_W_per_kg,
        "regularisation_W": solution.regularisation_W, "total_mass_kg": solution.total_mass_kg,
        "dense_grid_mean_power_W": float(np.trapezoid(objective_power, tr["t"]) / solution.period_s),
        "dense_grid_mean_joint_power_W": float(np.trapezoid(tr["power_abs_W"], tr["t"]) / solution.period_s),
        "morphology": {"wing_area_m2": float(solution.morphology[0]), "aspect_ratio": float(solution.morphology[1])},
        "mode": mode.record_mode,
        "folding": settings.folding, "free_morphology": settings.free_morphology,
        "sinusoidal_joints": settings.sinusoidal_joints,
        "pitch_rad": solution.pitch_rad if settings.wind_tunnel else None,
        "amplitudes_deg": {name: math.degrees(0.5 * (np.max(tr["q"][:, k]) - np.min(tr["q"][:, k])))
                           for k, name in enumerate(("dihedral", "shoulder_incidence", "wrist_sweep", "wrist_incidence"))},
        "transcription": {"scheme": col.scheme, "degree": col.degree, "intervals": col.intervals},
        "solver": {**solver_settings, "linear_solver_used": r.linear_solver,
                   "interval_functions": "compiled" if r.compiled else "virtual machine",
                   "interval_lane_code": ("programs" if r.lane_programs else "straight line") if r.compiled else None,
                   **solve_provenance(solver_settings.get("mumps_pivot_order", METIS), r.analyses_ordered),
                   "mumps_analyses_ordered": r.analyses_ordered, "interval_threads": r.interval_threads},
        "constraint_violations": r.violations,
        "violated_groups": [g for g, v in r.violations.items() if v > 1e-4],
        "seed": seed_info,
        "verification": verification,
        "objective": mode.objective_text, "objective_name": settings.objective,
        "objective_value": r.objective, "objective_unit": mode.objective.unit,
        "aerodynamics": {"model": mode.model.aerodynamics.name, "states": list(mode.model.aero_state_names),
                         **unsteadiness(solution, tr["q"])},
        "model_parameters": dict(zip(mode.model.parameters.names, map(float, mode.model.parameter_values))),
        **mode.extra_record(solution.beat, tr, solution.specific_power_W_per_kg),
    }


def unsteadiness(solution: OCPSolution, joints: np.ndarray) -> dict[str, float]:
    """How unsteady the answer's flow is: the reduced frequency ``k = pi f c / V`` (mean chord ``c``) and the
    Strouhal number ``St = f A / V``, ``A`` the wingtip's peak-to-peak height in body axes (inner panel at
    its dihedral, outer panel swept by the wrist: ``(1 + cos sweep) semispan / 2 sin dihedral``).  The
    quasi-steady models hold for ``k`` below about 0.1-0.15 (docs/flight_model.md)."""
    area, aspect = float(solution.morphology[0]), float(solution.morphology[1])
    semispan = 0.5 * math.sqrt(area * aspect)
    speed, frequency = solution.mode.settings.speed_m_s, solution.frequency_hz
    tip = 0.5 * semispan * (1.0 + np.cos(joints[:, 2])) * np.sin(joints[:, 0])
    return {"reduced_frequency": math.pi * frequency * math.sqrt(area / aspect) / speed,
            "strouhal_number": frequency * float(np.max(tip) - np.min(tip)) / speed}


SOLUTION_FILES = ("solution.json", "trajectory.npz", "ocp_solution.npz", "wingbeat.png")
FAILED_ATTEMPT_FOLDER = "failed_attempt"


def write_solution(folder: Path, solution: OCPSolution, record: dict[str, Any], seed_dense: dict[str, np.ndarray] | None
                   ) -> list[Path]:
    """``solution.json``, ``trajectory.npz``, ``ocp_solution.npz`` and ``wingbeat.png``, replaced together.

    A failed answer (unconverged, or not verified) never replaces a verified one: if ``folder`` holds a
    verified solve, the failed attempt is written to ``folder/failed_attempt`` instead (logged).  Returns
    the paths written."""
    from robur_opt.io import FileSet

    folder = Path(folder)
    if not is_verified(record) and holds_verified_solution(folder):
        LOG.warning("this solve failed (%s, verification %s): the verified solution in %s is kept; the failed "
                    "attempt is written to %s", record["status"],
                    "passed" if record["verification"]["passed"] else "failed", folder,
                    folder / FAILED_ATTEMPT_FOLDER)
        folder = folder / FAILED_ATTEMPT_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    r = solution.result
    png = render_png(*wingbeat_figure_job(solution, seed_dense), dpi=WINGBEAT_DPI)
    ocp_arrays = {"w": np.asarray(r.w), "lam_g": np.asarray(r.lam_g), "lam_x": np.asarray(r.lam_x),
                  "converged": np.asarray(r.converged)}
    dense = {name: np.asarray(values) for name, values in solution.dense.items()}
    record[DIGEST_KEY] = set_digests(record, dense, ocp_arrays)   # read_solve_set checks the set against it
    with FileSet() as files:
        files.write_json(folder / "solution.json", record)
        files.write_npz(folder / "trajectory.npz", **dense)
        files.write_npz(folder / "ocp_solution.npz", **ocp_arrays)
        files.write_bytes(folder / "wingbeat.png", png)
    return [folder / name for name in SOLUTION_FILES]


WINGBEAT_DPI = 90
"""``wingbeat.png``'s resolution [dots per inch] (16 x 9 inches)."""


def wingbeat_figure_job(solution: OCPSolution, seed_dense: dict[str, np.ndarray] | None
                        ) -> tuple[Callable[..., Any], tuple[Any, ...]]:
    """``wingbeat.png`` of ``solution`` as the renderer draws it: :func:`wingbeat_figure` and its arguments
    (what :func:`write_solution` renders, and :func:`prefetch_wingbeat_png` sends ahead)."""
    r, series = solution.result, ("t", "q", "tau", "qdot")
    title = (f"{'CONVERGED' if r.converged else 'NOT CONVERGED (' + r.status + ')'}: "
             f"V = {solution.speed_m_s:g} m/s, f = {solution.frequency_hz:.2f} Hz, "
             f"{solution.specific_power_W_per_kg:.2f} W/kg")
    return wingbeat_figure, ({k: solution.dense[k] for k in series}, solution.period_s,
                             None if seed_dense is None else {k: seed_dense[k] for k in series}, title)


def prefetch_wingbeat_png(solution: OCPSolution, seed_dense: dict[str, np.ndarray] | None) -> bool:
    """Send ``wingbeat.png`` of ``solution`` to the figure renderer ahead of :func:`write_solution` (the
    figure needs the decoded answer only, not its verification): drawn on the other core while this
    process re-simulates.  Returns whether it was sent."""
    return prefetch_figure(*wingbeat_figure_job(solution, seed_dense), dpi=WINGBEAT_DPI)


def wingbeat_figure(tr: dict[str, np.ndarray], period_s: float, seed_dense: dict[str, np.ndarray] | None,
                    title: str) -> Any:
    """``wingbeat.png``'s figure: each joint's angle, torque and |power| over the phase (one wing; the power
    both wings'), the seed sinusoid dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ("dihedral", "shoulder incidence", "wrist sweep", "wrist incidence")
    figure, axes = plt.subplots(3, 4, figsize=(16, 9), sharex=True)
    phase = tr["t"] / period_s
    for k in range(4):
        axes[0, k].plot(phase, np.degrees(tr["q"][:, k]), label="OCP optimum")
        axes[1, k].plot(phase, tr["tau"][:, k], label="OCP optimum")
        axes[2, k].plot(phase, 2 * np.abs(tr["tau"][:, k] * tr["qdot"][:, k]), label="OCP optimum")
        if seed_dense is not None:
            sp = seed_dense["t"] / seed_dense["t"][-1]
            axes[0, k].plot(sp, np.degrees(seed_dense["q"][:, k]), "--", label="seed sinusoid")
            axes[1, k].plot(sp, seed_dense["tau"][:, k], "--", label="seed sinusoid")
            axes[2, k].plot(sp, 2 * np.abs(seed_dense["tau"][:, k] * seed_dense["qdot"][:, k]), "--",
                            label="seed sinusoid")
        axes[0, k].set_title(names[k])
        axes[2, k].set_xlabel("phase t / T")
    axes[0, 0].set_ylabel("angle [deg]")
    axes[1, 0].set_ylabel("torque, one wing [N m]")
    axes[2, 0].set_ylabel("|power|, both wings [W]")
    axes[0, 0].legend(fontsize=8)
    for axis in axes.ravel():
        axis.grid(True, alpha=0.3)
    figure.suptitle(title)
    # fixed margins: tight_layout measured every label and took a quarter of the figure's time
    figure.subplots_adjust(left=0.05, right=0.99, bottom=0.06, top=0.92, wspace=0.25, hspace=0.12)
    return figure
