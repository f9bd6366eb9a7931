"""Every method `orncbf evaluate` accepts, by name: what each needs and how it is built.

A method is a safety filter over the obstacle-blind nominal controller (`FILTERS`), an MPC
planner alone (`PLANNERS`, under no filter) or a filter over a planner's u_ref (`orn+sdf_mpc`,
the paper's ground-robot setup). `METHODS` lists them all in the order error messages name
them; the evaluation spec, the command lines and the runner accept exactly these names, so a
new filter is one `FilterKind` here (and its class).

    kind = FILTERS["ecbf"]
    validate_filters(["orn", "ecbf"], dynamics, learned)     # EvaluationError naming each problem
    safety_filter = kind.build(FilterInputs("ecbf", spec, dynamics, sensor, models))
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from orncbf.dynamics import ControlAffineDynamics, DoubleIntegrator2D, DubinsCar
from orncbf.evaluation.dcbf_mpc import DCBFMPC
from orncbf.evaluation.learned import (
    LearnedCBF,
    LearnedModel,
    LearnedSource,
    ModelPayloads,
    PayloadSource,
    learned_margin,
)
from orncbf.evaluation.sdf_filters import DubinsSDFCBF, ExponentialCBF, NoFilter
from orncbf.evaluation.sdf_mpc import SDFMPC
from orncbf.sim import Filter, Sensor
from orncbf.solver_settings import SolverSettings

if TYPE_CHECKING:
    from schemas.evaluation import EvaluationSpec

# Grid nodes of the oracle's non-positional states where neither the spec nor a checkpoint gives them.
DEFAULT_ORACLE_NODES = {DubinsCar.name: (18,), DoubleIntegrator2D.name: (11, 11)}


class EvaluationError(ValueError):
    """Filters, checkpoints and spec that do not fit together."""


@dataclass(frozen=True)
class FilterInputs:
    """What a filter is built from: the spec, the robot, the sensor it observes with, and the
    learned models by variant (a learned filter's own, the oracle's grid nodes)."""

    name: str
    spec: EvaluationSpec
    dynamics: ControlAffineDynamics
    sensor: Sensor
    models: Mapping[str, LearnedModel]
    source: LearnedSource | None = None  # a learned filter's checkpoint or model server


@dataclass(frozen=True)
class FilterKind:
    """A safety filter: `build` makes one for a worker; the flags say what it needs."""

    name: str
    build: Callable[[FilterInputs], Filter]
    learned: bool = False  # ORN-/ON-CBF: needs a checkpoint (or server) of variant `name`
    solves_hj: bool = False  # one HJ solve per observation: `oracle.scenarios` caps its runs
    robot: type[ControlAffineDynamics] | None = None  # the dynamics it is written for (None: any)
    other_robots: str = ""  # the refusal for any other dynamics, {dynamics} its name
    cost: int = 2  # place in the workers' queue, slowest (0) first, so that the tail stays short


@dataclass(frozen=True)
class PlannerKind:
    """An MPC planner, built as `build(dynamics, cells, resolution, settings, control_rate)`;
    every planner solves with CasADi."""

    name: str
    build: type[SDFMPC]
    robot: type[DubinsCar] = DubinsCar


@dataclass(frozen=True)
class Method:
    """An accepted method name: a filter (`none` under a planner alone) and its planner, if any."""

    name: str
    filter: str
    planner: str | None = None


def _learned(inputs: FilterInputs) -> Filter:
    """ORN-/ON-CBF with payloads from the checkpoint in this process or from the server, with
    h − δ (the spec's margin, else the checkpoint's calibrated one; it replaces the server's)."""
    source = inputs.source
    assert source is not None
    margin = learned_margin(inputs.spec, inputs.models[inputs.name])
    if source.server:
        from orncbf.evaluation.remote import ServerPayloads

        payloads: PayloadSource = ServerPayloads(source.uri, source.token, margin)
    else:
        from orncbf.checkpoints.load import load_checkpoint

        payloads = ModelPayloads(load_checkpoint(source.uri).model, margin)
    return LearnedCBF(inputs.name, inputs.dynamics, payloads, inputs.spec.control.alpha)


def _ecbf(inputs: FilterInputs) -> Filter:
    assert isinstance(inputs.dynamics, DoubleIntegrator2D)
    return ExponentialCBF(inputs.dynamics, inputs.spec.control.ecbf_gains)


def _sdf_cbf(inputs: FilterInputs) -> Filter:
    assert isinstance(inputs.dynamics, DubinsCar)
    return DubinsSDFCBF(inputs.dynamics, inputs.spec.control.alpha)


def _oracle(inputs: FilterInputs) -> Filter:
    """The per-observation HJ solve on the sensor's grid; its other nodes from the spec, else the
    first checkpoint's grid, else `DEFAULT_ORACLE_NODES`."""
    from orncbf.evaluation.oracle import OracleCBF

    dynamics, options = inputs.dynamics, inputs.spec.oracle
    nodes = options.nodes or _checkpoint_nodes(inputs.models) or DEFAULT_ORACLE_NODES.get(dynamics.name)
    if nodes is None or len(nodes) != dynamics.state_dim - 2:
        raise EvaluationError(
            f"oracle.nodes = {nodes} must give {dynamics.state_dim - 2} node counts for the "
            f"non-positional states {list(dynamics.state_names[2:])}"
        )
    settings = SolverSettings.from_spec(options, patch=options.patch)
    sensor = inputs.sensor
    return OracleCBF(dynamics, sensor.cells, sensor.resolution, nodes, settings, inputs.spec.control.alpha)


def _checkpoint_nodes(models: Mapping[str, LearnedModel]) -> tuple[int, ...] | None:
    for model in models.values():
        if model.patch_shape is not None:
            return model.patch_shape[2:]
    return None


def _by_name(*kinds: Any) -> dict[str, Any]:
    return {kind.name: kind for kind in kinds}


FILTERS: Mapping[str, FilterKind] = _by_name(
    FilterKind("orn", _learned, learned=True, cost=1),  # a CNN pass per observation
    FilterKind("on", _learned, learned=True, cost=1),
    FilterKind(
        "ecbf",
        _ecbf,
        robot=DoubleIntegrator2D,
        other_robots="'ecbf' is the double integrator's ECBF; {dynamics} uses 'sdf_cbf'",
    ),
    FilterKind(
        "sdf_cbf",
        _sdf_cbf,
        robot=DubinsCar,
        other_robots="'sdf_cbf' is the Dubins car's SDF-CBF; {dynamics} uses 'ecbf'",
    ),
    FilterKind("oracle", _oracle, solves_hj=True, cost=0),  # an HJ solve per observation
    FilterKind("none", lambda inputs: NoFilter(inputs.dynamics)),
)
PLANNERS: Mapping[str, PlannerKind] = _by_name(PlannerKind("sdf_mpc", SDFMPC), PlannerKind("dcbf_mpc", DCBFMPC))
METHODS: Mapping[str, Method] = _by_name(
    *(Method(name, name) for name in FILTERS),
    *(Method(name, "none", name) for name in PLANNERS),
    Method("orn+sdf_mpc", "orn", "sdf_mpc"),
    Method("on+sdf_mpc", "on", "sdf_mpc"),
)
METHOD_NAMES: tuple[str, ...] = tuple(METHODS)
LEARNED: tuple[str, ...] = tuple(name for name, kind in FILTERS.items() if kind.learned)
ORACLE = "oracle"  # the reference `orncbf diagnose` reads a filter's collisions against


def run_cost(label: str) -> int:
    """A run label's place in the workers' queue: its filter's `cost`; a label with a planner
    (`method@N<horizon>`) the default."""
    kind = FILTERS.get(label)
    return FilterKind.cost if kind is None else kind.cost


def unknown_method(name: str) -> str:
    """The one-line refusal of a name that is not a method."""
    return f"{name!r} is not a filter (accepted: {', '.join(METHOD_NAMES)})"


def validate_filters(filters: Sequence[str], dynamics: ControlAffineDynamics, learned: Mapping[str, Any]) -> None:
    """Every method known, fitting the robot, every learned filter given a checkpoint; else an
    `EvaluationError` naming each problem (the first of each method)."""
    problems = []
    for name in filters:
        method = METHODS.get(name)
        if method is None:
            problems.append(unknown_method(name))
            continue
        kind = FILTERS[method.filter]
        planner = None if method.planner is None else PLANNERS[method.planner]
        if kind.learned and kind.name not in learned:
            problems.append(f"{name!r} needs a checkpoint of variant {kind.name!r} (--checkpoint PATH)")
        elif planner is not None and not isinstance(dynamics, planner.robot):
            robot = planner.robot.name
            problems.append(f"{name!r} plans for {robot} (the paper's ground robot); {dynamics.name} has no MPC")
        elif planner is not None and importlib.util.find_spec("casadi") is None:
            problems.append(f"{name!r} needs CasADi: pip install 'orncbf[mpc]'")
        elif kind.robot is not None and not isinstance(dynamics, kind.robot):
            problems.append(kind.other_robots.format(dynamics=dynamics.name))
    if len(set(filters)) != len(filters):
        problems.append(f"filters {list(filters)} name a filter twice")
    if problems:
        raise EvaluationError("filters: " + "; ".join(problems))
