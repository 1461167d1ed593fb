"""Study many runs: comparisons, Pareto fronts, stability maps, advice, sweeps, studies and
their reports (docs/architecture.md)."""
