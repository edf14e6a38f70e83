# The paper's Table 1 scenario, made safe between samples: the keep-out sphere is enforced at
# four sub-samples of every 60 s interval as well (every 12 s), so the continuous trajectory
# stays outside r_min (the paper's samples-only constraint dips to 43.6 m inside the 50 m sphere).
# Every other field keeps paper.yaml's value.  Units: km, km/s, s, N.
mpc:
  # The terminal set of natural motion (drake_inspect/mpc/terminal_set.py): alpha_N on a centred drift-free
  # orbit whose coast stays in [r_min, min(r_max, 155.48 m)] for all time.  Gamma_f = 5e-6 km^2 (paper.yaml's)
  # is reachable: a coast within 155.48 m keeps it for all time, and the least a coasting orbit holds is
  # 8.153e-7 km^2 on a circle at r_min (python sims/reachable_covariance.py --scenario sims/scenarios/safe.yaml).
  terminal_set: nmt
  # The set's two Gram rows make some solves harder.  SNOPT's quasi-Newton Hessian, rebuilt every solve, stalls on
  # them at two steps of the steady state (feasible, the merit function flat) unless it is reset: with a reset
  # every 10 updates every step converges, at a median 12 major iterations against 16, within the 1000 below (at
  # Table 1's 200 three steps still stop at the limit; docs/stability.md).
  snopt_hessian_frequency: 10              # SNOPT Hessian frequency [updates]
  max_iterations: 1000                     # major iterations
  keep_out_between_samples: 4              # K: r_min at t_k + j dt/5, j = 1..4
  passive_safety_horizon_s: 0.0            # T_p [s]: off (optional; costs solve time: docs/benchmark.md)
