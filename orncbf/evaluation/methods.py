"""Run labels and planners of the evaluation methods (the methods: `orncbf.evaluation.filters`).

A method name is a filter (`orn`, `sdf_cbf`, `none`, ...: over the obstacle-blind nominal
controller), a planner (`sdf_mpc`, `dcbf_mpc`: the MPC alone) or `filter+planner`
(`orn+sdf_mpc`: the learned filter at the control rate over the planner's u_ref, the paper's
ground-robot setup). A method with a planner runs once per horizon of the spec's
`mpc.horizons`; each such run is labelled `method@N<horizon>` (`orn+sdf_mpc@N10`), which is
the name results, tables and figures carry.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

from orncbf.dynamics import DubinsCar
from orncbf.evaluation.filters import METHODS, PLANNERS

if TYPE_CHECKING:
    from orncbf.evaluation.sdf_mpc import SDFMPC
    from orncbf.sim import Sensor
    from schemas.evaluation import MPCSpec

_LABEL = re.compile(r"^(?P<method>.+)@N(?P<horizon>[0-9]+)$")


def split_method(name: str) -> tuple[str, str | None]:
    """(filter, planner or None): `orn+sdf_mpc` → (orn, sdf_mpc), `sdf_mpc` → (none, sdf_mpc), `orn` → (orn, None);
    a name that is no method (a run label among them) is (name, None)."""
    method = METHODS.get(name)
    return (method.filter, method.planner) if method is not None else (name, None)


def run_labels(methods: Sequence[str], horizons: Sequence[int]) -> tuple[str, ...]:
    """Every run label: a method with a planner once per horizon, the others as they are."""
    labels: list[str] = []
    for name in methods:
        if split_method(name)[1] is None:
            labels.append(name)
        else:
            labels.extend(f"{name}@N{horizon}" for horizon in horizons)
    return tuple(labels)


def parse_label(label: str) -> tuple[str, int | None]:
    """(method, horizon or None) of a run label."""
    match = _LABEL.match(label)
    return (match["method"], int(match["horizon"])) if match else (label, None)


def build_planner(
    planner: str, dynamics: DubinsCar, sensor: Sensor, options: MPCSpec, horizon: int, control_rate: float
) -> SDFMPC:
    """The planner `planner` (a name of `PLANNERS`) for `sensor`'s grid at `horizon` steps (imports casadi)."""
    from orncbf.evaluation.sdf_mpc import MPCSettings

    settings = MPCSettings(
        horizon=horizon,
        step=options.step_s,
        rate_hz=options.rate_hz,
        margin=options.margin,
        goal_weight=options.goal_weight,
        control_weight=options.control_weight,
        gamma=options.gamma,
        max_solve_s=options.max_solve_s,
        max_iter=options.max_iter,
    )
    return PLANNERS[planner].build(dynamics, sensor.cells, sensor.resolution, settings, control_rate)
