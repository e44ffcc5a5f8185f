"""Step convergence of the flight simulator on fast wingbeats (8-10 Hz), the case that sets the step.

    python benchmarks/timestep_convergence.py [--individuals 40]

Prints, for each fixed step, the largest and median error of the two GA objectives over the individuals
that fly the whole ten seconds, against a 0.25 ms reference.
"""

from __future__ import annotations

import argparse

import numpy as np

from robur_opt.models.dynamics import default_flight_model
from robur_opt.models.wingbeat import N_GENES, gene_bounds
from robur_opt.simulation.flight import FlightSimulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--individuals", type=int, default=40)
    args = parser.parse_args()
    model = default_flight_model()
    lower, upper = gene_bounds(model.config)
    rng = np.random.default_rng(1)
    genes = lower + (upper - lower) * rng.uniform(size=(args.individuals, N_GENES))
    genes[:, 2] = rng.uniform(8.0, 10.0, args.individuals)

    def run(dt: float):
        return FlightSimulator(model, max_time_step_s=dt, steps_per_wingbeat=10).run(genes, 10.0)[0]

    reference = run(2.5e-4)
    ok = ~reference.diverged
    print(f"{ok.sum()} of {args.individuals} individuals fly the full 10 s (reference step 0.25 ms)")
    print(f"{'step [ms]':>9s} {'same flags':>10s} {'power rel. err max':>19s} {'median':>9s} "
          f"{'horiz. err max [m]':>19s} {'median':>9s}")
    for dt in (5e-4, 1e-3, 2e-3, 2.5e-3, 4e-3, 5e-3):
        result = run(dt)
        power = np.abs(result.specific_power_W_per_kg[ok] / reference.specific_power_W_per_kg[ok] - 1.0)
        horizontality = np.abs(result.horizontality_m[ok] - reference.horizontality_m[ok])
        print(f"{dt * 1e3:9.2f} {str(bool(np.all(result.diverged == reference.diverged))):>10s} "
              f"{power.max():19.2e} {np.median(power):9.2e} {horizontality.max():19.2e} {np.median(horizontality):9.2e}")


if __name__ == "__main__":
    main()
