"""``wedgemc bench``: the benchmark suite, its report and the solve_ivp baseline."""
