"""The information-aware MPC (eqs. 22-33): parameters, the program and its parts, the independent check,
the safety policy, the solvers and the paper's literal transcription."""
