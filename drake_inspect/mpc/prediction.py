"""The program's covariance prediction, in one of two formulations: eigenvalue channels or full blocks.

Both add the covariance part of eq. 22 and the terminal row of eq. 33 to a program whose positions
are ``xi[k, :3]`` (in :attr:`position_unit_km`), and turn a solution back into tr(Gamma_k).

* :class:`ChannelCovariance`, where the channels are exact (isotropic noise, no gate, a fixed target:
  :mod:`~drake_inspect.mpc.channels`): C channels carried as s = ln(lam) (values 0 to -18, all
  derivatives O(1)), eq. 32 as one row per stage and channel, tr(Gamma_k) = sum_c m_c e^{s_c}.
* :class:`BlockCovariance` elsewhere: no covariance variables at all.  Given P(t_i), Gamma_1..Gamma_N
  are a function of the planned positions alone, so the covariance cost and the terminal row call
  :class:`~drake_inspect.mpc.horizon.HorizonCovariance`.  Positions are carried in m: the gates turn
  over metres at the keep-out radius, and in km the reduced Hessian is badly scaled.
"""

import numpy as np
import pydrake.symbolic as sym
from pydrake.solvers import MathematicalProgram

from drake_inspect.estimation.kalman import variance_step
from drake_inspect.mpc.channels import covariance_channels
from drake_inspect.mpc.horizon import HorizonCovariance, with_analytic_jacobian
from drake_inspect.mpc.params import MpcParams
from drake_inspect.sensing.model import MeasurementModel

#: Decision variables of the full-block program hold positions in this unit (m).
BLOCK_POSITION_UNIT_KM = 1e-3


class ChannelCovariance:
    """The eigenvalue channels: C distinct eigenvalues of P(t_i) and their multiplicities.

    Args:
        model: the measurement model (its isotropic v, eq. 16).
        process_noise_km2: w, km^2.
        params: the horizon N and Gamma_f (km^2).
        num_channels: C.
    """

    position_unit_km = 1.0
    full_blocks = False

    def __init__(self, model: MeasurementModel, process_noise_km2: float, params: MpcParams, num_channels: int):
        self.model = model
        self._w = float(process_noise_km2)
        self._params = params
        self.num_channels = int(num_channels)

    def add_variables(self, prog: MathematicalProgram) -> dict[str, np.ndarray]:
        """s (N+1, C) = ln(lam_k,c) and the multiplicities m (C), with s_0 and m fixed by bounds at each solve."""
        N, C = self._params.horizon_steps, self.num_channels
        self._s = s = prog.NewContinuousVariables(N + 1, C, "s")
        self._m = m = prog.NewContinuousVariables(C, "m")
        self._initial_channels = prog.AddBoundingBoxConstraint(np.zeros(C), np.zeros(C), s[0])
        self._multiplicities = prog.AddBoundingBoxConstraint(np.zeros(C), np.zeros(C), m)
        return {"s": s, "m": m}

    def add_rows(self, prog: MathematicalProgram, xi: np.ndarray, terminal_slack) -> None:
        """Eq. 32 per stage and channel in log form, and eq. 33 (with the soft bound's sigma if given)."""
        p, s, m = self._params, self._s, self._m
        N, C, w = p.horizon_steps, self.num_channels, self._w
        for k in range(N):
            r = xi[k + 1, :3]
            log_v = sym.log(self.model.isotropic_variance(r))
            for c in range(C):
                prior = sym.exp(s[k, c]) + w
                # s' = ln v + ln(lam + w) - ln(lam + w + v): eq. 32 in log form.
                residual = s[k + 1, c] - (log_v + sym.log(prior) - sym.log(prior + sym.exp(log_v)))
                prog.AddConstraint(residual, 0.0, 0.0)
        terminal_trace = sum(m[c] * sym.exp(s[N, c]) for c in range(C))
        terminal_excess = terminal_trace / p.terminal_covariance_trace_km2
        if terminal_slack is not None:
            terminal_excess = terminal_excess - terminal_slack
        prog.AddConstraint(terminal_excess, -np.inf, 1.0)

    def add_cost(self, prog: MathematicalProgram, xi: np.ndarray, weight: float) -> None:
        """``weight`` tr(Gamma_k), k = 1..N (eq. 22 weights every k once; k = 0 is the constant added to J*)."""
        s, m, C = self._s, self._m, self.num_channels
        for k in range(1, self._params.horizon_steps + 1):
            prog.AddCost(weight * sum(m[c] * sym.exp(s[k, c]) for c in range(C)))

    def start(self, covariance_blocks: np.ndarray, time_s: float) -> float:
        """Fixes P(t_i) for the next solve; returns how many eigenvalues it has (the approach guess's count)."""
        self._variances, self._multiplicities_now = covariance_channels(covariance_blocks, self.num_channels)
        log_variances = np.log(self._variances)
        self._initial_channels.evaluator().set_bounds(log_variances, log_variances)
        self._multiplicities.evaluator().set_bounds(self._multiplicities_now, self._multiplicities_now)
        return float(self._multiplicities_now.sum())

    def guess(self, initial_guess: np.ndarray, index: dict[str, np.ndarray], states: np.ndarray) -> float:
        """Writes the channels along the guessed states into ``initial_guess``; returns its tr(Gamma_N), km^2."""
        guess_channels = self._channel_trajectory(states)
        initial_guess[index["s"]] = np.log(guess_channels).reshape(-1)
        initial_guess[index["m"]] = self._multiplicities_now
        return float(guess_channels[-1] @ self._multiplicities_now)

    def _channel_trajectory(self, states: np.ndarray) -> np.ndarray:
        # In Python floats: with a channel or few, numpy's per-call overhead would be most of the cost.
        rows = [self._variances.tolist()]
        for v in self.model.isotropic_variance(np.atleast_2d(states[1:, :3])).tolist():
            rows.append([variance_step(lam, self._w, v) for lam in rows[-1]])
        return np.array(rows)

    def traces(
        self, solution: np.ndarray, index: dict[str, np.ndarray], states: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """(tr(Gamma_k), k = 0..N, km^2; tr P(t_i), km^2) of a solution vector."""
        channels = np.exp(solution[index["s"]].reshape(-1, self.num_channels))
        return channels @ self._multiplicities_now, float(self._multiplicities_now @ self._variances)


class BlockCovariance:
    """Every point's 3x3 block, as a function of the planned positions (no covariance variables).

    Args:
        model: the measurement model (noise, smooth gates, target).
        process_noise_km2: w, km^2.
        params: the horizon N, Gamma_f (km^2) and the prediction's smoothing and update.
        time_step_s: dt, s.
    """

    position_unit_km = BLOCK_POSITION_UNIT_KM
    full_blocks = True
    num_channels = 1

    def __init__(self, model: MeasurementModel, process_noise_km2: float, params: MpcParams, time_step_s: float):
        self.model = model
        self._params = params
        self.horizon = HorizonCovariance(
            model,
            process_noise_km2,
            params.horizon_steps,
            time_step_s,
            params.smoothing,
            params.visibility_update,
        )

    def add_variables(self, prog: MathematicalProgram) -> dict[str, np.ndarray]:
        return {}

    def add_rows(self, prog: MathematicalProgram, xi: np.ndarray, terminal_slack) -> None:
        """tr(Gamma_N) <= Gamma_f (1 + sigma) on r_1..r_N (and sigma), by HorizonCovariance, in log form.

        ln(tr(Gamma_N) / Gamma_f) - ln(1 + sigma) <= 0 is the same set.  A point barely in sight at r_N
        contributes its prior times a logistic tail, so tr(Gamma_N) is close to exponential in r; its
        logarithm is close to linear, so SNOPT's linearized row holds over a step.  On sunlit.yaml's
        approach this took the iteration-limit steps to convergence (docs/model.md, "Which program").
        """
        positions = xi[1:, :3].reshape(-1)
        soft = terminal_slack is not None
        variables = np.append(positions, terminal_slack) if soft else positions
        prog.AddConstraint(
            self._terminal_covariance_row(soft), [-np.inf], [0.0], variables, description="terminal_covariance"
        )

    def add_cost(self, prog: MathematicalProgram, xi: np.ndarray, weight: float) -> None:
        """``weight`` sum_{k=1..N} tr(Gamma_k) on r_1..r_N (m), with its analytic gradient."""
        self._cost_weight = weight
        prog.AddCost(
            with_analytic_jacobian(self._covariance_cost, scalar=True),
            xi[1:, :3].reshape(-1),
            description="covariance_cost",
        )

    def start(self, covariance_blocks: np.ndarray, time_s: float) -> float:
        if len(covariance_blocks) != self.model.num_points:
            raise ValueError(
                f"covariance has {len(covariance_blocks)} blocks, the model {self.model.num_points} points"
            )
        self._blocks = covariance_blocks
        self._time_s = time_s
        return 3.0 * len(covariance_blocks)

    def guess(self, initial_guess: np.ndarray, index: dict[str, np.ndarray], states: np.ndarray) -> float:
        self.horizon.set_start(self._time_s, self._blocks)
        return float(self.horizon.evaluate(states[1:, :3]).traces[-1])

    def traces(
        self, solution: np.ndarray, index: dict[str, np.ndarray], states: np.ndarray
    ) -> tuple[np.ndarray, float]:
        trace = self.horizon.evaluate(states[1:, :3]).traces
        return trace, float(np.trace(self._blocks, axis1=1, axis2=2).sum())

    def _covariance_cost(self, x: np.ndarray, with_jacobian: bool):
        # weight sum_{k=1..N} tr(Gamma_k) on r_1..r_N (m), and its gradient.
        unit = self.position_unit_km
        evaluation = self.horizon.evaluate(unit * x)
        value = np.array([self._cost_weight * evaluation.traces[1:].sum()])
        if not with_jacobian:
            return value, None
        return value, self._cost_weight * unit * evaluation.trace_jacobian.sum(axis=0).reshape(1, -1)

    def _terminal_covariance_row(self, soft: bool):
        bound = self._params.terminal_covariance_trace_km2
        size = 3 * self._params.horizon_steps
        unit = self.position_unit_km

        def row(x: np.ndarray, with_jacobian: bool):
            # ln(tr(Gamma_N) / Gamma_f) - ln(1 + sigma) on [r_1..r_N (m), sigma?].
            evaluation = self.horizon.evaluate(unit * x[:size])
            terminal = evaluation.traces[-1]
            allowed = 1.0 + x[size] if soft else 1.0
            value = np.array([np.log(terminal / bound) - np.log(allowed)])
            if not with_jacobian:
                return value, None
            gradient = evaluation.trace_jacobian[-1].reshape(-1) * (unit / terminal)
            if soft:
                gradient = np.append(gradient, -1.0 / allowed)
            return value, gradient.reshape(1, -1)

        return with_analytic_jacobian(row)
