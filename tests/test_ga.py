"""The epsilon-MOGA against known fronts, its constraint handling, reproducibility, resumption and executors."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.ga.algorithm import EpsilonMOGA
from robur_opt.ga.executor import DaskExecutor, InProcessExecutor, ProcessPoolExecutor
from robur_opt.ga.indicators import hypervolume_2d, igd_plus
from robur_opt.ga.problem import Evaluation
from robur_opt.ga.run import RunSettings, evolve
from robur_opt.ga.zdt import EXACT_HYPERVOLUME, ZDT
from robur_opt.models.wingbeat import GENE_NAMES


def run_zdt(number: int, evaluations: int = 25000, seed: int = 1, epsilon: float = 0.002) -> EpsilonMOGA:
    problem = ZDT(number)
    ga = EpsilonMOGA(problem.lower, problem.upper, epsilon=[epsilon, epsilon], population_size=100, seed=seed)
    while ga.evaluations < evaluations:
        X = ga.ask()
        e = problem.evaluate(X)
        ga.tell(X, e.F, e.violation)
    return ga


@pytest.mark.parametrize("number", [1, 2, 3])
def test_zdt_hypervolume_within_one_percent_after_25000_evaluations(number):
    ga = run_zdt(number)
    _, F = ga.archive.arrays(30)
    hv = hypervolume_2d(F, (1.1, 1.1))
    assert hv == pytest.approx(EXACT_HYPERVOLUME[number], rel=0.01)
    assert igd_plus(F, ZDT(number).exact_front()) < 0.01


def test_hypervolume_of_the_exact_fronts():
    for number, exact in EXACT_HYPERVOLUME.items():
        assert hypervolume_2d(ZDT(number).exact_front(200001), (1.1, 1.1)) == pytest.approx(exact, abs=1e-4)


@dataclass(frozen=True)
class ConstrainedToy:
    """Minimise (x, 1 - x) on [0, 1]^2, feasible only where x2 >= 0.5 (violation 0.5 - x2)."""

    n_var = 2
    n_obj = 2
    lower = np.zeros(2)
    upper = np.ones(2)
    variable_names = ("x1", "x2")
    objective_names = ("f1", "f2")

    def build(self):
        return self

    def evaluate(self, X):
        violation = np.maximum(0.0, 0.5 - X[:, 1])
        F = np.column_stack([X[:, 0], 1.0 - X[:, 0] + X[:, 1]])
        return Evaluation(F=np.where(violation[:, None] > 0, np.nan, F), violation=violation)


def test_constraints_feasible_beats_infeasible_and_infeasible_are_recorded():
    problem = ConstrainedToy()
    result = evolve(InProcessExecutor(problem), problem.lower, problem.upper,
                    RunSettings(population_size=20, generations=15, seed=3, epsilon=(0.05, 0.05),
                                hypervolume_reference=(2.0, 2.0)), log=lambda _: None)
    assert np.all(result.archive_X[:, 1] >= 0.5)               # the archive is feasible
    assert np.any(result.records["rec_violation"] > 0)        # infeasible ones were met and kept
    assert len(result.records["rec_violation"]) == 16 * 20
    # x2 is pushed to its constraint boundary: f2 = 1 - f1 + x2 is smallest at x2 = 0.5
    assert np.median(result.archive_X[:, 1]) < 0.6


def test_same_seed_same_archive_other_seed_other_archive():
    a, b, c = run_zdt(1, 2000, seed=5), run_zdt(1, 2000, seed=5), run_zdt(1, 2000, seed=6)
    assert np.array_equal(a.archive.arrays(30)[1], b.archive.arrays(30)[1])
    assert not np.array_equal(a.archive.arrays(30)[1], c.archive.arrays(30)[1])


def test_resume_after_a_kill_gives_the_uninterrupted_archive(tmp_path):
    problem = ZDT(1)
    settings = RunSettings(population_size=20, generations=12, seed=11, epsilon=(0.01, 0.01),
                           hypervolume_reference=(1.1, 1.1))
    quiet = lambda _: None  # noqa: E731
    whole = evolve(InProcessExecutor(problem), problem.lower, problem.upper, settings, tmp_path / "a", log=quiet)
    evolve(InProcessExecutor(problem), problem.lower, problem.upper, settings, tmp_path / "b", log=quiet,
           stop_after_generation=5)
    resumed = evolve(InProcessExecutor(problem), problem.lower, problem.upper, settings, tmp_path / "b",
                     resume=True, log=quiet)
    assert np.array_equal(whole.archive_F, resumed.archive_F)
    assert np.array_equal(whole.archive_X, resumed.archive_X)
    assert np.array_equal(whole.records["rec_X"], resumed.records["rec_X"])
    assert len(list((tmp_path / "b").glob("checkpoint_gen*.npz"))) == 1  # old checkpoints cleaned up
    other = RunSettings(population_size=20, generations=12, seed=12, epsilon=(0.01, 0.01))
    with pytest.raises(ValueError, match="different run"):
        evolve(InProcessExecutor(problem), problem.lower, problem.upper, other, tmp_path / "b", resume=True, log=quiet)


def test_executors_agree():
    problem = ZDT(2, n_var=8)
    X = np.random.default_rng(0).uniform(size=(13, 8))
    reference = InProcessExecutor(problem).evaluate(X)
    pool = ProcessPoolExecutor(problem, workers=2)
    try:
        pooled = pool.evaluate(X)
    finally:
        pool.close()
    np.testing.assert_array_equal(pooled.F, reference.F)
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        distributed = DaskExecutor(problem, client).evaluate(X)
    np.testing.assert_array_equal(distributed.F, reference.F)


def test_evolve_cli_outputs_and_resume(tmp_path):
    out = tmp_path / "run"
    common = ["evolve", "--speed", "10", "--population", "8", "--seed", "2", "--executor", "inprocess",
              "--set", "flight.duration_s=1.0", "--out", str(out)]
    assert main(common + ["--generations", "1"]) == 0
    rows = list(csv.DictReader((out / "archive.csv").open()))
    assert rows, "the archive holds at least one member"
    for column in list(GENE_NAMES) + ["horizontality_m", "specific_power_W_per_kg", "dihedral_amplitude_deg",
                                       "mean_power_W", "total_mass_kg"]:
        assert column in rows[0]
    meta = json.loads((out / "archive.json").read_text())
    for key in ("seed", "budget", "speed_m_s", "folding", "epsilons", "evaluations", "wall_time_s"):
        assert key in meta
    assert meta["evaluations"] == 16
    evaluations = list(csv.DictReader((out / "evaluations.csv").open()))
    assert len(evaluations) == 16
    assert main(common + ["--generations", "2", "--resume"]) == 2  # different budget: refused, named
    assert (out / "pareto.png").exists()


def test_no_folding_pins_the_sweep(tmp_path):
    out = tmp_path / "rigid"
    assert main(["evolve", "--speed", "10", "--population", "8", "--generations", "1", "--executor", "inprocess",
                 "--no-folding", "--set", "flight.duration_s=0.5", "--out", str(out)]) in (0, 4)
    rows = list(csv.DictReader((out / "evaluations.csv").open()))
    assert all(float(r["wrist_sweep_amplitude_rad"]) == 0.0 for r in rows)
    assert json.loads((out / "archive.json").read_text())["folding"] is False


def test_hypervolume_against_a_grid_count():
    """The sweep-line hypervolume equals the area of dominated cells counted on a fine grid."""
    rng = np.random.default_rng(9)
    F = rng.uniform(0, 1, size=(40, 2))
    grid = (np.arange(2000) + 0.5) / 2000 * 1.1
    gx, gy = np.meshgrid(grid, grid)
    dominated = np.zeros(gx.shape, dtype=bool)
    for f in F:
        dominated |= (gx >= f[0]) & (gy >= f[1])
    assert hypervolume_2d(F, (1.1, 1.1)) == pytest.approx(dominated.mean() * 1.21, abs=2e-3)
