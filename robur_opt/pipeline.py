"""The chain GA -> seed -> OCP -> motor set-points as library calls, in memory (no files needed)::

    import robur_opt as ro
    run = ro.evolve(speed_m_s=10.0, population=16, generations=4, seed=1)
    seed = run.seed("min-power")                       # also "knee" or an archive index
    solution = ro.solve(seed, intervals=25)            # verified free-joint optimum
    drive = ro.solve(seed, intervals=25, mechanism=True)   # mechanism in the loop
    drive.export("motors.csv", rate_Hz=1000)           # CSV + JSON sidecar; refuses what the motors cannot do
    solution.sample(200)                               # t, q, qdot, tau, power_abs_W on a uniform grid

The command line does the same through files; these calls are what a script or a notebook uses.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.runtime import check_settings
from robur_opt.arguments import ga_budget, real_number, whole_number
from robur_opt.config_schema import OCP_SPEED_RANGE_M_S, SIMULATION_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.ga.executor import EXECUTORS, make_executor
from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.objectives import OBJECTIVE_NAMES, FlightProblemSpec
from robur_opt.ga.outputs import write_run_outputs
from robur_opt.ga.run import RunResult, RunSettings
from robur_opt.ga.run import evolve as run_ga
from robur_opt.io import output_folder
from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.models.wingbeat import GENE_NAMES, genes_as_dict
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_run import default_coarse_grid, solve_mechanism_wingbeat
from robur_opt.ocp.mechanism_settings import DEFAULT_LINKAGE_BOUNDS, MechanismSettings
from robur_opt.ocp.periodic_flight import FlightOCPSettings, Seed
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import pick_member, trim_pitch
from robur_opt.ocp.solution import OCPSolution
from robur_opt.ocp.solver import IpoptSettings


class SolveFailed(RuntimeError):
    """IPOPT did not converge, or the re-simulation did not verify the answer; ``solution`` holds the failed
    attempt (never to be acted on) and its ``record``."""

    def __init__(self, solution: OCPSolution) -> None:
        record = solution.record
        super().__init__(f"the solve failed: {record['status']}, verification "
                         f"{'passed' if record['verification']['passed'] else 'failed'}")
        self.solution = solution


@dataclass
class GARun:
    """A finished GA run at one speed: its archive (``result``) and what it was run for."""

    result: RunResult
    speed_m_s: float
    folding: bool
    model: FlightModel

    @property
    def archive(self) -> list[dict[str, float]]:
        """The archive members, each a dict of genes and objectives (names as in archive.csv)."""
        return [{**genes_as_dict(x), **dict(zip(OBJECTIVE_NAMES, map(float, f)))}
                for x, f in zip(self.result.archive_X, self.result.archive_F)]

    def seed(self, pick: str | int = "min-power", tolerance_m: float = 1.0) -> Seed:
        """The OCP's starting point from the archive.

        Parameters
        ----------
        pick : str or int
            ``"min-power"`` (the lowest power within ``tolerance_m`` of level flight, else the most level
            member), ``"knee"`` (the front's knee) or an archive index.
        tolerance_m : float
            How far from level [m] a ``min-power`` member may fly.

        Returns
        -------
        Seed
            Genes, the body pitch (the wingbeat's wind-tunnel trim), source, power, and this run's speed and
            folding setting.
        """
        if isinstance(pick, (bool, np.bool_)) or not isinstance(pick, (str, int, np.integer)):
            raise UserInputError(f"pick={pick!r} must be 'min-power', 'knee' or an archive index")
        real_number(tolerance_m, 0.0, 1e3, "tolerance_m", "m")
        index = pick_member(self.archive, str(pick), tolerance_m)
        genes = np.array(self.result.archive_X[index], float)
        return Seed(genes, trim_pitch(self.model, genes, self.speed_m_s), f"GA archive member {index} ({pick})",
                    float(self.result.archive_F[index, 1]), self.speed_m_s, self.folding)

    def write(self, folder: str | Path) -> list[Path]:
        """The run's files, as ``robur-opt evolve`` writes them.

        Parameters
        ----------
        folder : str or Path
            Where to write ``archive.csv``, ``archive.json``, ``evaluations.csv`` and ``pareto.png``.

        Returns
        -------
        list of Path
            The files written.
        """
        return write_run_outputs(self.result, Path(folder), GENE_NAMES, OBJECTIVE_NAMES,
                                 {"speed_m_s": self.speed_m_s, "folding": self.folding})


def evolve(speed_m_s: float, population: int = 40, generations: int = 25, seed: int = 0, folding: bool = True,
           epsilon: tuple[float, float] = (0.05, 0.5), executor: str = "inprocess",
           config_path: str | None = None) -> GARun:
    """The epsilon-MOGA over the sinusoidal wingbeat at ``speed_m_s`` [m/s], in memory.

    Parameters
    ----------
    speed_m_s : float
        Target flight speed [m/s].
    population : int
        Individuals per generation (even, at least 4).
    generations : int
        Generations after the first.
    seed : int
        Random seed: the same seed gives the same archive.
    folding : bool
        Allow the wrist sweep (False pins it at zero).
    epsilon : tuple of float
        The archive's box sizes: horizontality [m], specific power [W/kg].
    executor : str
        ``"inprocess"``, ``"process"`` or ``"dask"``.
    config_path : str, optional
        A vehicle TOML (the embedded defaults when None).

    Returns
    -------
    GARun
        The archive and every evaluation, with :meth:`GARun.seed` to start the OCP from.
    """
    check_settings()
    real_number(speed_m_s, *SIMULATION_SPEED_RANGE_M_S, "speed_m_s", "m/s")
    ga_budget(population, generations, epsilon)
    whole_number(seed, 0, 2**32 - 1, "seed")
    if not isinstance(folding, (bool, np.bool_)):
        raise UserInputError(f"folding={folding!r} must be True or False")
    if executor not in EXECUTORS:
        raise UserInputError(f"executor={executor!r} must be one of {', '.join(EXECUTORS)}")
    config = load_vehicle_config(config_path)
    spec = FlightProblemSpec(speed_m_s=float(speed_m_s), folding=folding, config_path=config_path,
                             threads=(os.cpu_count() or 1) if executor == "inprocess" else 1)
    settings = RunSettings(population_size=population, generations=generations, seed=seed, epsilon=tuple(epsilon))
    lower, upper = flight_genome_bounds(config, folding)
    pool = make_executor(executor, spec)
    try:
        result = run_ga(pool, lower, upper, settings, log=lambda line: None)
    finally:
        pool.close()
    model = default_flight_model() if config_path is None else FlightModel(config)
    return GARun(result, float(speed_m_s), folding, model)


def solve(seed: Seed, intervals: int = 25, degree: int = 3, scheme: str = "radau", mechanism: bool = False,
          speed_m_s: float | None = None, folding: bool | None = None, wind_tunnel: bool = False,
          ipopt: IpoptSettings | None = None, motor: BrushlessMotor | None = None,
          model: FlightModel | None = None, out: str | Path | None = None, allow_failure: bool = False,
          crank_modes: tuple[str, ...] = ("revolving", "oscillating"), free_linkage: bool = False,
          coarse_intervals: int | None = None, **settings: Any) -> OCPSolution:
    """The periodic minimum-power wingbeat from ``seed``: free joints, or (``mechanism``) the mechanism and
    motors in the loop (every crank mode tried, the best verified kept).

    Parameters
    ----------
    seed : Seed
        The starting wingbeat (:meth:`GARun.seed` gives one, with its speed and folding setting).
    intervals, degree, scheme : int, int, str
        The collocation: N intervals, degree 1-5, ``"radau"`` or ``"legendre"``.
    mechanism : bool
        Solve with the linkage and motors in the loop (after the free-joint optimum it starts from).
    speed_m_s : float, optional
        Flight speed [m/s]; the seed's when None.
    folding : bool, optional
        Allow the wrist sweep; the seed's setting when None.
    wind_tunnel : bool
        Hold the body at the speed instead of flying it.
    ipopt : IpoptSettings, optional
        Solver settings.
    motor : BrushlessMotor, optional
        The motor behind the gearheads (``mechanism``); the embedded ``motor.toml`` when None.
    model : FlightModel, optional
        The flight model; the embedded vehicle when None.
    out : str or Path, optional
        Also write the solve's files there (as ``robur-opt solve --out``).
    allow_failure : bool
        Return a failed solve (unconverged or unverified) instead of raising.
    crank_modes : tuple of str
        With ``mechanism``: the front and rear crank modes to combine (each combination is solved, the
        best verified kept).
    free_linkage : bool
        With ``mechanism``: the linkage lengths are design variables too (within
        :data:`robur_opt.ocp.mechanism_settings.DEFAULT_LINKAGE_BOUNDS`).
    coarse_intervals : int, optional
        With ``mechanism``: compare the crank-mode combinations on this many intervals first and solve only
        the best at ``intervals`` (None: half of them from 16 intervals up, as ``solve --mechanism``; 0: every
        combination at ``intervals``).
    **settings
        Further :class:`FlightOCPSettings` fields (``free_morphology``, ``sinusoidal_joints``, ...).

    Returns
    -------
    OCPSolution
        The verified answer, with ``record`` (the ``solution.json`` content), ``sample`` and ``export``.

    Raises
    ------
    SolveFailed
        When IPOPT fails or the re-simulation does not verify the answer (unless ``allow_failure``).
    """
    check_settings()
    if not isinstance(seed, Seed):
        raise UserInputError(f"seed={seed!r} must be a Seed (GARun.seed gives one)")
    if free_linkage and not mechanism:
        raise UserInputError("solve: free_linkage designs the mechanisms' lengths: it needs mechanism=True")
    if coarse_intervals is not None and not mechanism:
        raise UserInputError("solve: coarse_intervals compares the crank-mode combinations: it needs mechanism=True")
    speed = speed_m_s if speed_m_s is not None else seed.speed_m_s
    if speed is None:
        raise UserInputError("solve: the seed does not say its speed; give speed_m_s")
    real_number(speed, *OCP_SPEED_RANGE_M_S, "speed_m_s", "m/s")
    transcription = Collocation(intervals, degree, scheme)   # its values checked before any work
    if motor is not None and not isinstance(motor, BrushlessMotor):
        raise UserInputError(f"motor={motor!r} must be a BrushlessMotor (BrushlessMotor.from_config(path) reads "
                             "a TOML file) or None")
    if model is not None and not isinstance(model, FlightModel):
        raise UserInputError(f"model={model!r} must be a FlightModel or None")
    if out is not None:
        if not isinstance(out, (str, Path)):
            raise UserInputError(f"out={out!r} must be a folder's path or None")
        output_folder(out, "out")
    folding = folding if folding is not None else (seed.folding if seed.folding is not None else True)
    model = model or default_flight_model()
    problem = FlightOCPSettings(float(speed), wind_tunnel=wind_tunnel, folding=folding, **settings)
    if mechanism:
        solution, _ = solve_mechanism_wingbeat(model, problem, transcription, seed,
                                               MechanismSettings(motor=motor or BrushlessMotor.from_config(),
                                                                 motor_source="embedded motor.toml" if motor is None
                                                                 else "a motor given to robur_opt.solve",
                                                                 linkage_bounds=DEFAULT_LINKAGE_BOUNDS
                                                                 if free_linkage else None),
                                               ipopt, None if out is None else Path(out), crank_modes, crank_modes,
                                               coarse=default_coarse_grid(transcription, coarse_intervals))
    else:
        solution, _ = solve_wingbeat(model, problem, transcription, seed, ipopt, None,
                                     None if out is None else Path(out), stability=True)
    if not solution.verified and not allow_failure:
        raise SolveFailed(solution)
    return solution
