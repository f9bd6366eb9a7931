"""SDF-MPC: the paper's nominal local planner for the Dubins car (sec. V-B), CasADi with IPOPT.

Over a horizon of N steps of `step` s (paper: 0.1 s) from the current state x_0,

    min   Σ_{k=1..N} w_g ‖p_k − goal‖² + Σ_{k=0..N−1} w_u ω_k²
    s.t.  x_{k+1} = RK4(x_k, ω_k),  |ω_k| ≤ ω_max,  d̂(p_k) ≥ margin  (k = 1..N)

with d̂ the bilinear SDF of the latest observation (`orncbf.interpolation.bilinear`: node
(i, j) at origin + (i + ½, j + ½) r, held constant outside the outermost nodes). The
observation's SDF values are a parameter of one NLP built per planner, through CasADi's
parametric `interpolant(..., 'linear', node_grid, 1)`; positions are clamped to the node
span first because CasADi's linear interpolant extrapolates where ours is held constant.
Its second derivative is taken as zero (the field is piecewise bilinear), which IPOPT's
exact-Hessian mode tolerates.

The planner is a nominal controller with an `observe` hook (`orncbf.sim.Planner`): the loop
calls it every tick (200 Hz) and it replans every 1/rate_hz s (paper: 20 Hz), holding ω_0
between replans. Each solve is warm-started from the previous solution shifted by the time
since it was computed (`solve`; how it is solved: `orncbf.evaluation.mpc_solver`). A replan
that fails, is screened out as infeasible or runs past `max_solve_s` of CPU time falls back to
the last good plan, read at the current time (the previous plan shifted), and is counted.

`casadi` is imported here only, so the library imports without it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from orncbf.dynamics import DubinsCar
from orncbf.evaluation.mpc_solver import SolverOptions
from orncbf.interpolation import bilinear
from orncbf.sdf import signed_distance
from orncbf.sim import Observation

TIMED_OUT = "Maximum_CpuTime_Exceeded"  # IPOPT's status past max_cpu_time; also a replan over its budget
SCREENED = "Infeasible_First_Step"  # no ω_0 meets the first step's obstacle constraint: IPOPT not called
# Neighbouring node values of `signed_distance` differ by at most one cell, so each partial
# derivative of the bilinear d̂ is at most 1 and d̂ is √2-Lipschitz.
SDF_LIPSCHITZ = math.sqrt(2.0)


Guess = tuple[np.ndarray, np.ndarray]  # (N+1, 3) states and (N,) controls, robot-centred frame


class PlannerError(ValueError):
    """Planner settings that do not define an MPC."""


@dataclass(frozen=True)
class MPCSettings:
    """One MPC's knobs; `gamma` is used by DCBF-MPC only."""

    horizon: int = 10  # N prediction steps
    step: float = 0.1  # s per prediction step
    rate_hz: float = 20.0  # replanning rate
    margin: float = 0.1  # m kept from the observed obstacles, d̂ ≥ margin
    goal_weight: float = 1.0  # w_g
    control_weight: float = 0.1  # w_u
    gamma: float = 0.1  # DCBF decay: h(x_{k+1}) ≥ (1 − γ) h(x_k); tuned, schemas.evaluation.MPCSpec
    max_solve_s: float = 0.05  # IPOPT max_cpu_time: a 20 Hz loop allows 50 ms
    max_iter: int = 100
    solver: SolverOptions = field(default_factory=SolverOptions)  # the solve strategy (`mpc_solver`): the fast preset

    def __post_init__(self) -> None:
        if self.horizon < 1:
            raise PlannerError(f"mpc horizon must be >= 1 step, got {self.horizon}")
        if not (self.step > 0 and self.rate_hz > 0 and self.max_solve_s > 0 and self.max_iter >= 1):
            raise PlannerError(
                f"mpc step ({self.step} s), rate_hz ({self.rate_hz}), max_solve_s ({self.max_solve_s}) "
                f"and max_iter ({self.max_iter}) must be > 0"
            )
        if not (self.margin >= 0 and self.goal_weight > 0 and self.control_weight >= 0):
            raise PlannerError("mpc margin and control_weight must be >= 0, goal_weight > 0")
        if not 0 < self.gamma <= 1:
            raise PlannerError(f"dcbf gamma must be in (0, 1], got {self.gamma}")


@dataclass(frozen=True)
class Plan:
    """One solution: states (N+1, 3) and controls (N,) in the world frame, computed at `time`."""

    states: np.ndarray
    controls: np.ndarray
    time: float
    success: bool
    status: str
    multipliers: Any = None  # IPOPT's (lam_x, lam_g) at this solution, to warm-start the next solve

    def control_at(self, time_s: float, step: float) -> float:
        """ω of this plan at `time_s` (zero-order hold per step, the last one held past the horizon)."""
        k = min(max(math.floor((time_s - self.time) / step + 1e-9), 0), len(self.controls) - 1)
        return float(self.controls[k])


class SDFMPC:
    """SDF-MPC for the Dubins car; build once per (grid, horizon), then `reset` per run."""

    name = "sdf_mpc"

    def __init__(
        self,
        dynamics: DubinsCar,
        cells: tuple[int, int],
        resolution: float,
        settings: MPCSettings = MPCSettings(),
        control_rate: float = 200.0,
    ) -> None:
        if not isinstance(dynamics, DubinsCar):
            raise PlannerError(f"the MPC planners are for dubins_car, got {dynamics.name}")
        self.dynamics = dynamics
        self.settings = settings
        self.cells = (int(cells[0]), int(cells[1]))
        self.resolution = float(resolution)
        self.ticks_per_replan = max(1, round(control_rate / settings.rate_hz))
        self.tick_seconds = 1.0 / control_rate
        self._solvers, self._bounds = self._build()
        self._field = np.zeros(self.cells)
        self._values = np.zeros(self.cells[0] * self.cells[1])
        self._centre = np.zeros(2)
        self.reset()

    # --- the NLP --------------------------------------------------------------------

    def _sdf(self, ca: Any) -> Any:
        """d̂ as a CasADi function of (position (2,), node values (H·W,), x fastest)."""
        h, w = self.cells
        r = self.resolution
        xs = (np.arange(h) + 0.5) * r - h * r / 2.0  # node centres, robot-centred frame
        ys = (np.arange(w) + 0.5) * r - w * r / 2.0
        interpolant = ca.interpolant("sdf", "linear", [xs, ys], 1)
        low, high = np.array([xs[0], ys[0]]), np.array([xs[-1], ys[-1]])
        return lambda position, values: interpolant(ca.fmin(ca.fmax(position, low), high), values)

    def obstacle_constraints(self, h: list[Any]) -> list[Any]:
        """g_k ≥ 0 from h_k = d̂(p_k) − margin at p_0..p_N (CasADi expressions or numbers): here
        h_k ≥ 0 for k ≥ 1."""
        return h[1:]

    def _rk4(self, x: Any, u: Any, stack: Any, cos: Any, sin: Any) -> Any:
        """The state one prediction step on from x under ω = u (CasADi or numpy, by `stack`)."""
        speed, dt = self.dynamics.speed, self.settings.step

        def rate(z: Any) -> Any:
            return stack([speed * cos(z[2]), speed * sin(z[2]), u])

        k1 = rate(x)
        k2 = rate(x + dt / 2 * k1)
        k3 = rate(x + dt / 2 * k2)
        k4 = rate(x + dt * k3)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def _build(self) -> tuple[dict[bool, Any], dict[str, Any]]:
        """IPOPT on the NLP, by whether a solve starts from given multipliers (`SolverOptions.ipopt`),
        and the bounds."""
        import casadi as ca

        s = self.settings
        n = s.horizon
        states = ca.SX.sym("x", 3, n + 1)
        controls = ca.SX.sym("w", n)
        parameters = ca.SX.sym("p", 3 + 2 + self.cells[0] * self.cells[1])
        start, goal, values = parameters[0:3], parameters[3:5], parameters[5:]

        def stack(entries: list[Any]) -> Any:
            return ca.vertcat(*entries)

        dynamics_gaps = [states[:, 0] - start]
        cost: Any = 0
        for k in range(n):
            x, u = states[:, k], controls[k]
            dynamics_gaps.append(states[:, k + 1] - self._rk4(x, u, stack, ca.cos, ca.sin))
            cost += s.goal_weight * ca.sumsqr(states[0:2, k + 1] - goal) + s.control_weight * u**2
        sdf = self._sdf(ca)
        obstacles = self.obstacle_constraints([sdf(states[0:2, k], values) - s.margin for k in range(n + 1)])
        constraints = ca.vertcat(*dynamics_gaps, *obstacles)
        variables = ca.vertcat(ca.vec(states), controls)
        problem: dict[str, Any] = {"x": variables, "p": parameters, "f": cost, "g": constraints}
        solvers = {
            warm: ca.nlpsol(self.name, "ipopt", problem, s.solver.ipopt(s.max_solve_s, s.max_iter, warm))
            for warm in ((False, True) if s.solver.warm_multipliers else (False,))
        }
        omega = self.dynamics.max_turn_rate
        gaps, count = 3 * (n + 1), len(obstacles)
        bounds = {
            "lbx": np.concatenate([np.full(3 * (n + 1), -np.inf), np.full(n, -omega)]),
            "ubx": np.concatenate([np.full(3 * (n + 1), np.inf), np.full(n, omega)]),
            "lbg": np.zeros(gaps + count),
            "ubg": np.concatenate([np.zeros(gaps), np.full(count, np.inf)]),
        }
        return solvers, {name: ca.DM(bound) for name, bound in bounds.items()}  # converted once, not per solve

    # --- the loop's side --------------------------------------------------------------

    def reset(self) -> None:
        """Forget the last plan and the counters (a new run)."""
        self._tick = 0
        self._plan: Plan | None = None
        self._fell_back = False  # the last replan failed
        self._side = 0  # the arc tried after the next fallback (`_guesses`)
        self._control = 0.0
        self.solve_seconds: list[float] = []
        self.fallbacks = 0
        self.timeouts = 0
        self.screened = 0
        self.fallback_times: list[float] = []  # s: when each fallback replan ran (`orncbf diagnose` reads them)

    @property
    def last_plan(self) -> Plan | None:
        """The last successful plan of this run (what a failed solve falls back to)."""
        return self._plan

    def observe(self, observation: Observation) -> None:
        if observation.occupancy.shape != self.cells or not math.isclose(observation.resolution, self.resolution):
            raise PlannerError(
                f"the planner was built for {self.cells} cells at {self.resolution} m, the observation has "
                f"{observation.occupancy.shape} at {observation.resolution} m"
            )
        self._field = signed_distance(observation.occupancy, observation.resolution).astype(np.float64)
        self._values = self._field.ravel(order="F")  # CasADi's grid order: the first axis fastest
        self._centre = np.asarray(observation.centre, dtype=np.float64)

    def __call__(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """ω for this tick: a replan every `ticks_per_replan` ticks, ω_0 held in between."""
        if self._tick % self.ticks_per_replan == 0:
            self.replan(state, goal, self._tick * self.tick_seconds)
        self._tick += 1
        return np.array([self._control])

    def replan(self, state: np.ndarray, goal: np.ndarray, now: float) -> Plan:
        """One replan at time `now`: solve, keep the plan or fall back (counted), set ω to hold."""
        plan = self.solve(state, goal, now)
        self._fell_back = not plan.success
        if plan.success:
            self._plan = plan
        else:
            self.fallbacks += 1
            self.fallback_times.append(now)
            self.timeouts += plan.status == TIMED_OUT
            self.screened += plan.status == SCREENED
        self._control = self._plan.control_at(now, self.settings.step) if self._plan is not None else 0.0
        return plan

    def solve(self, state: np.ndarray, goal: np.ndarray, now: float = 0.0, warm: bool = True) -> Plan:
        """The NLP from `state` (world frame) at time `now`, from one initial guess after another
        (`_guesses`) until one succeeds or the replan's `max_solve_s` of CPU time is spent. With
        `SolverOptions.screen_first_step`, a state from which no ω_0 meets the first step's
        constraint fails at once (`SCREENED`). The solve time is the CPU time of the replan
        (process time: a loaded machine does not inflate it, as it would wall time); the plan is
        the first success, else the last attempt's (failed) iterate."""
        import casadi as ca

        started = time.process_time()
        local = np.array([state[0] - self._centre[0], state[1] - self._centre[1], state[2]], dtype=np.float64)
        if self.settings.solver.screen_first_step and self._first_step_infeasible(local):
            self.solve_seconds.append(time.process_time() - started)
            return self._screened(local, now)
        # converted once per replan (H·W values), not once per attempt
        parameters = ca.DM(np.concatenate([local, np.asarray(goal, dtype=np.float64) - self._centre, self._values]))
        for guess, multipliers in self._guesses(local, now, warm and self._plan is not None):
            plan = self._attempt(guess, multipliers, parameters, now)
            if plan.success or time.process_time() - started >= self.settings.max_solve_s:
                break
        spent = time.process_time() - started
        self.solve_seconds.append(spent)
        if plan.success and spent > self.settings.max_solve_s:  # too late for this replan: a timeout
            return Plan(plan.states, plan.controls, plan.time, False, TIMED_OUT)
        return plan

    def _guesses(self, local: np.ndarray, now: float, warm: bool) -> list[tuple[Guess, Any]]:
        """The initial guesses of one replan in the order tried, each with IPOPT multipliers to
        start from (or None). Warm: the last good plan shifted to `now` (with its multipliers,
        `SolverOptions.warm_multipliers`), then full-rate arcs to the left and to the right;
        cold: straight ahead, then the arcs. A straight guess through a thin wall sees only the
        gradient of d̂ across it, which no turn follows; the arcs also end runs of fallbacks in
        which every replan starts from the same stale plan. In such a run, a replan after a
        fallback tries `SolverOptions.arcs_after_fallback` of the two arcs (one: the sides
        alternate from replan to replan)."""
        options = self.settings.solver
        omega = self.dynamics.max_turn_rate
        arcs: list[tuple[Guess, Any]] = [(self._arc(local, omega), None), (self._arc(local, -omega), None)]
        if not warm:
            return [(self._arc(local, 0.0), None), *arcs]
        assert self._plan is not None
        first = (self._shifted(local, now), self._plan.multipliers if options.warm_multipliers else None)
        if self._fell_back and options.arcs_after_fallback < 2:
            self._side = (self._side + 1) % 2
            return [first, *arcs[self._side : self._side + options.arcs_after_fallback]]
        return [first, *arcs]

    def _attempt(self, guess: Guess, multipliers: Any, parameters: Any, now: float) -> Plan:
        n = self.settings.horizon
        start = {} if multipliers is None else {"lam_x0": multipliers[0], "lam_g0": multipliers[1]}
        solver = self._solvers[multipliers is not None]
        solution = solver(x0=np.concatenate([guess[0].ravel(), guess[1]]), p=parameters, **self._bounds, **start)
        stats = solver.stats()
        flat = np.asarray(solution["x"]).ravel()
        states = flat[: 3 * (n + 1)].reshape(n + 1, 3).copy()  # CasADi vec() is column-major: x_k contiguous
        states[:, :2] += self._centre
        success, status = bool(stats["success"]), str(stats["return_status"])
        return Plan(states, flat[3 * (n + 1) :].copy(), now, success, status, (solution["lam_x"], solution["lam_g"]))

    def _first_step_infeasible(self, local: np.ndarray) -> bool:
        """No ω_0 meets the first obstacle constraint g_0 ≥ 0, so the NLP has no solution.

        g_0 depends on x_0 (given) and p_1 = RK4(x_0, ω_0) only, and p_1 moves by at most
        v·ω_max·dt²/2 as ω_0 sweeps [−ω_max, ω_max] (an arc's sagitta, 2.5 mm at the paper's
        numbers), so every p_1 lies within v·ω_max·dt²/4 of the one for −ω_max, 0 or ω_max. g_0
        changes at most SDF_LIPSCHITZ times as much as p_1 (it holds d̂(p_1) with coefficient 1),
        so g_0 < −(that bound + 1 mm) at all three rules out every ω_0, with a millimetre to
        spare for IPOPT's constraint tolerance."""
        omega = self.dynamics.max_turn_rate
        turns = np.array([-omega, 0.0, omega])
        x0 = np.repeat(local[:, None], 3, axis=1)  # (3 states, 3 turns)
        positions = np.stack([x0[:2, 0], *self._rk4(x0, turns, np.stack, np.cos, np.sin)[:2].T])  # (4, 2)
        h, _ = bilinear(self._field, -0.5 * self.resolution * np.array(self.cells), self.resolution, positions)
        h = h - self.settings.margin
        first = np.array([self.obstacle_constraints([h[0], h[k]])[0] for k in (1, 2, 3)])
        spread = self.dynamics.speed * omega * self.settings.step**2 / 4
        return bool(np.all(first < -(SDF_LIPSCHITZ * spread + 1e-3)))

    def _screened(self, local: np.ndarray, now: float) -> Plan:
        """The failed plan of a screened replan: straight ahead (never used: it is a failure)."""
        states, controls = self._arc(local, 0.0)
        states[:, :2] += self._centre
        return Plan(states, controls, now, False, SCREENED)

    def _shifted(self, local: np.ndarray, now: float) -> Guess:
        """(N+1, 3) states and (N,) controls, local frame: the last plan read from `now` on."""
        assert self._plan is not None
        s = self.settings
        grid = self._plan.time + s.step * np.arange(s.horizon + 1)
        times = now + s.step * np.arange(s.horizon + 1)
        states = np.stack([np.interp(times, grid, self._plan.states[:, i]) for i in range(3)], axis=-1)
        states[:, :2] -= self._centre
        states[:, 2] += 2 * math.pi * round((local[2] - states[0, 2]) / (2 * math.pi))  # θ is wrapped in the loop
        states[0] = local
        return states, np.array([self._plan.control_at(t, s.step) for t in times[:-1]])

    def _arc(self, local: np.ndarray, omega: float) -> Guess:
        """The exact Dubins rollout at constant ω from `local` (a straight line at ω = 0)."""
        s = self.settings
        t = s.step * np.arange(s.horizon + 1)
        v, theta0 = self.dynamics.speed, float(local[2])
        theta = theta0 + omega * t
        if omega == 0.0:
            x, y = local[0] + v * t * math.cos(theta0), local[1] + v * t * math.sin(theta0)
        else:
            x = local[0] + v / omega * (np.sin(theta) - math.sin(theta0))
            y = local[1] - v / omega * (np.cos(theta) - math.cos(theta0))
        return np.stack([x, y, theta], axis=-1), np.full(s.horizon, omega)

    def statistics(self) -> dict[str, Any]:
        """The run's solve counts and times (JSON-able), for the run record."""
        seconds = np.asarray(self.solve_seconds)
        return {
            "planner": self.name,
            "horizon": self.settings.horizon,
            "solves": len(seconds),
            "fallbacks": self.fallbacks,
            "timeouts": self.timeouts,
            "screened": self.screened,
            "solve_ms_mean": float(seconds.mean() * 1e3) if len(seconds) else 0.0,
            "solve_ms_p99": float(np.percentile(seconds, 99) * 1e3) if len(seconds) else 0.0,
            "solve_ms_max": float(seconds.max() * 1e3) if len(seconds) else 0.0,
        }
