# Solver settings for the planner. Any CasADi nlpsol plugin can be chosen with `solver:`;
# the block of the same name holds its options.
nlp1:
  solver: ipopt
  weights:            # baseline objective: h * sum_k w_tau |tau/tau_max|^2 + w_lam |lam/(m g)|^2
    tau: 1.0
    lam: 1.0
  ipopt:
    print_level: 0            # roloma prints its own progress line per iteration
    sb: "yes"
    linear_solver: mumps
    mumps_pivot_order: 6      # QAMD: measured fastest for this KKT structure
    tol: 1.0e-6
    constr_viol_tol: 1.0e-7
    acceptable_tol: 1.0e-4
    acceptable_iter: 10
    max_iter: 500
    mu_strategy: monotone           # measured 24–28 % faster than adaptive, same optima (bench/NLP1_SPEED_STUDY.md)
    fast_step_computation: "yes"
    mumps_mem_percent: 10           # IPOPT's default 1000 % extra workspace cost 0.15 s of page faults per solve
    hessian_approximation: exact
nlp3:
  solver: ipopt
  formulation: vertices   # exact-robust: a response per vertex of a polytope inscribed in the sphere of forces
                          # (roloma_planner.nlp.directions); "paper": the paper's linear response K-bar (Sec. 3.4.3)
  vertices: 12            # icosahedron: the exact SUF is at least 0.795 x the vertex radius (6: 0.577, 42: 0.934)
  exact_floor_rounds: 0   # with the floor: re-solves adding exact cuts where the exact SUF is below the baseline's
                          # (planner._exact_floor). Off: wheel and lever at 25 Hz from the standing, an unseen and the
                          # simulator's settled pose end with no mesh point below in 1-4 re-solves, but from the settled
                          # wheel stance they cost 7x the first solve (51 s against 7 s; README, exact robustness)
  mu_init_intervals: 100  # ipopt.mu_init below is for a plan of 100 intervals (the wheel's 4 s at 25 Hz) and is
                          # scaled by 100 / N: the objective is a mean over the mesh, IPOPT's barrier a sum over it.
                          # Wheel, vertices (paper's), fixed -> scaled: 50 Hz 24.7 -> 14.5 s (8.7 -> 6.6 s), 100 Hz
                          # 64.9 -> 33.8 s (11.6 -> 9.6 s), the same exact SUF gains (README, exact robustness)
  weights:            # objective: -rho * mean(SUF / 100 N) + optional baseline-style regularisation
    rho: 1.0
    tau: 0.1
    lam: 0.1
  ipopt:
    print_level: 0
    sb: "yes"
    linear_solver: mumps
    mumps_pivot_order: 6
    tol: 1.0e-6
    constr_viol_tol: 1.0e-7
    acceptable_tol: 1.0e-4
    acceptable_iter: 10
    max_iter: 1000
    mu_strategy: monotone     # NLP 3 is warm-started near the optimum, inside the cones: adaptive took
    mu_init: 1.0e-5           # 770-1000 iterations on the lever, monotone from a small mu 21-46
    fast_step_computation: "yes"  # wheel and lever, 25 Hz, both formulations: the same optima (to 1e-13),
                                  # 14-26 % less time (README, exact robustness)
    mumps_mem_percent: 10     # (as nlp1: MUMPS grows it itself when a factorization needs more)
    hessian_approximation: exact
