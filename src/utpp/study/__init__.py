"""Studies on the simulations: statistics, controller comparisons, parameter sweeps, Pareto
fronts, the regime map and the paper's and baselines' studies, with the folders they write."""
