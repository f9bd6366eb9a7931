"""How one MPC replan is solved: a screen before IPOPT, the initial guesses tried and IPOPT's
options, as named presets (`SolverOptions.preset`).

`reference` is the planners' first version: IPOPT's defaults, and every failed replan retried
from full-rate left and right arcs while its CPU budget lasts. `fast`, the default, finds the
same plans for a quarter of the CPU (bench/mpc_solve.py replays recorded closed loops through
both; docs/benchmarks.md). In those closed loops a successful solve took 5–9 IPOPT iterations
and a failed one 30–40, three attempts per failed replan, so failures were most of the CPU:

- `screen_first_step`: the first predicted position p_1 is fixed to within millimetres by the
  state (0.1 s at 1 m/s, |ω| ≤ 0.5 rad/s), so where no ω_0 meets the first step's obstacle
  constraint the NLP is infeasible and IPOPT is not called (`SDFMPC._first_step_infeasible`):
  a fifth to a third of all replans, every one of which IPOPT also failed.
- `restoration` off (`max_resto_iter` 0): a warm start that IPOPT's filter line search cannot
  improve fails after ~10 iterations instead of 20–40 more that prove local infeasibility; the
  arc retries, not the restoration phase, are what rescue such replans.
- `warm_multipliers`: the warm start carries IPOPT's multipliers of the last plan and starts
  near the barrier's end (μ_init 1e-4): about half the iterations per successful warm solve
  (DCBF-MPC, N = 20: median 4 instead of 8).
- `arcs_after_fallback`: the arcs are what end a run of fallbacks in which every replan starts
  from the same stale plan; a replan after a fallback tries one of them, the side alternating,
  instead of both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

PRESETS = ("reference", "fast")


@dataclass(frozen=True)
class SolverOptions:
    """The solve strategy of one planner; `preset` gives the two that bench/mpc_solve.py compares."""

    screen_first_step: bool = True  # no IPOPT call where the first step's constraint cannot be met
    restoration: bool = False  # IPOPT's feasibility restoration phase (max_resto_iter 0 turns it off)
    warm_multipliers: bool = True  # the warm start carries the last solution's multipliers too
    arcs_after_fallback: int = 1  # arc guesses (of 2) a replan tries after a fallback

    def __post_init__(self) -> None:
        if self.arcs_after_fallback not in (0, 1, 2):
            raise ValueError(f"arcs_after_fallback must be 0, 1 or 2, got {self.arcs_after_fallback}")

    @classmethod
    def preset(cls, name: str) -> SolverOptions:
        if name == "reference":
            return cls(screen_first_step=False, restoration=True, warm_multipliers=False, arcs_after_fallback=2)
        if name == "fast":
            return cls()
        raise ValueError(f"mpc solver preset {name!r} is not one of {', '.join(PRESETS)}")

    def ipopt(self, max_solve_s: float, max_iter: int, warm: bool = False) -> dict[str, Any]:
        """CasADi nlpsol options for IPOPT, silent, within the replan's CPU budget; `warm`: for a
        solve from given multipliers (a cold guess keeps IPOPT's own start)."""
        options: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_cpu_time": max_solve_s,
            "ipopt.max_iter": max_iter,
        }
        if warm and self.warm_multipliers:  # start at the given point and multipliers, near the barrier's end
            options["ipopt.warm_start_init_point"] = "yes"
            options["ipopt.warm_start_bound_push"] = 1e-6
            options["ipopt.warm_start_mult_bound_push"] = 1e-6
            options["ipopt.mu_init"] = 1e-4
        if not self.restoration:
            options["ipopt.max_resto_iter"] = 0
        return options
