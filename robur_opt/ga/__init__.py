"""Epsilon-dominance multi-objective genetic algorithm (NSGA-II loop with an epsilon archive)."""
