"""One worker's evaluation: the robot, the filters and their sensors, built once; then runs.

    evaluation = Evaluation(spec, {"orn": LearnedSource("runs/orn/best")}, filters=["orn", "ecbf", "none"])
    result = evaluation.run("in_domain", 3, "orn")     # {"record": {...}, "series": ... }

Each learned filter observes the world with its checkpoint's observation (cells,
resolution, robot-centred frame from the manifest), so the hypernetwork always sees
the d̄ it was trained on; the hand-designed filters, the oracle and no filter use the
spec's sensor (which defaults to the first checkpoint's observation).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from orncbf.dynamics import ControlAffineDynamics, DubinsCar, make_dynamics
from orncbf.evaluation.filters import FILTERS, LEARNED, METHODS, EvaluationError, FilterInputs, validate_filters
from orncbf.evaluation.learned import LearnedModel, LearnedSource
from orncbf.evaluation.methods import build_planner, parse_label, run_labels
from orncbf.evaluation.metrics import run_record
from orncbf.evaluation.scenarios import build_scenario
from orncbf.sim import Filter, Sensor, StallRule, Trajectory, nominal_controller, simulate

if TYPE_CHECKING:
    from orncbf.evaluation.sdf_mpc import SDFMPC
    from schemas.evaluation import EvaluationSpec


@dataclass
class _Plugin:
    filter: Filter
    sensor: Sensor
    planner: SDFMPC | None = None  # the nominal controller, where it is an MPC planner


def describe_source(source: LearnedSource) -> LearnedModel:
    """The learned model behind `source`: its checkpoint's manifest, or the server's /v1/model."""
    if source.server:
        from orncbf.client import ModelClient

        with ModelClient(source.uri, token=source.token) as client:
            return LearnedModel.from_model_info(client.model_info())
    from orncbf.checkpoints.read import read_manifest

    return LearnedModel.from_manifest(read_manifest(source.uri)[1])


class Evaluation:
    """Filters and sensors for one spec, ready to run any (set, scenario, filter)."""

    def __init__(
        self, spec: EvaluationSpec, learned: Mapping[str, LearnedSource], filters: Sequence[str] | None = None
    ) -> None:
        self.spec = spec
        self.dynamics = make_dynamics(spec.dynamics.name, dict(spec.dynamics.parameters))
        methods = tuple(filters or spec.filters)
        validate_filters(methods, self.dynamics, learned)
        self.filter_names = run_labels(methods, spec.mpc.horizons)  # a method with a planner once per horizon
        self.models = {name: describe_source(learned[name]) for name in LEARNED if name in learned}
        for name, model in self.models.items():
            _check_checkpoint(name, model, self.dynamics)
        for name in self.filter_names:
            sensor_for(spec, name, self.models)  # every sensor resolves before anything is built
        self.sets = {s.name: s for s in spec.sets}
        self.nominal = nominal_controller(
            self.dynamics, spec.control.lqr_q, spec.control.lqr_r, spec.control.heading_gain
        )
        self.dt = 1.0 / spec.control.rate_hz
        self.plugins = {name: self._plugin(name, learned) for name in self.filter_names}

    # --- building ---------------------------------------------------------------------

    def _plugin(self, name: str, learned: Mapping[str, LearnedSource]) -> _Plugin:
        method_name, horizon = parse_label(name)
        method = METHODS[method_name]
        sensor = sensor_for(self.spec, name, self.models)
        kind = FILTERS[method.filter]
        inputs = FilterInputs(kind.name, self.spec, self.dynamics, sensor, self.models, learned.get(kind.name))
        plugin = _Plugin(kind.build(inputs), sensor)
        if method.planner is not None:  # `filter+planner@N<horizon>`: the filter over the planner's u_ref
            assert isinstance(self.dynamics, DubinsCar) and horizon is not None
            control_rate = self.spec.control.rate_hz
            plugin.planner = build_planner(method.planner, self.dynamics, sensor, self.spec.mpc, horizon, control_rate)
        return plugin

    # --- running ----------------------------------------------------------------------

    def simulate(self, set_name: str, index: int, filter_name: str, keep_observations: bool = False) -> Trajectory:
        """The closed loop of one scenario with one run label, as `run` records it (`orncbf diagnose`
        replays collisions through here); a label's planner, if any, holds its statistics afterwards."""
        scenario = build_scenario(self.spec, self.sets[set_name], index, self.dynamics)
        plugin = self.plugins[filter_name]
        if plugin.planner is not None:
            plugin.planner.reset()
        return simulate(
            scenario,
            self.dynamics,
            self.nominal if plugin.planner is None else plugin.planner,
            plugin.filter,
            plugin.sensor,
            filter_rate=self.spec.control.rate_hz,
            sensor_rate=self.spec.sensor.rate_hz,
            robot_radius=self.spec.robot_radius,
            stall=None if self.spec.stall is None else StallRule(self.spec.stall.speed, self.spec.stall.duration),
            keep_observations=keep_observations,
        )

    def run(self, set_name: str, index: int, filter_name: str, keep_series: bool = False) -> dict[str, Any]:
        """One scenario with one filter: {"set", "index", "filter", "record", "series"?, "snapshot"?}."""
        plugin = self.plugins[filter_name]
        trajectory = self.simulate(set_name, index, filter_name, keep_observations=keep_series)
        result: dict[str, Any] = {
            "set": set_name,
            "index": index,
            "filter": filter_name,
            "record": run_record(trajectory, self.dt),
        }
        if plugin.planner is not None:
            result["record"]["mpc"] = plugin.planner.statistics()  # solves, fallbacks, solve times
        if keep_series:
            every = max(1, round(self.spec.control.rate_hz / self.spec.series_rate_hz))
            result["series"] = {
                "t": (np.arange(len(trajectory.states))[::every] * self.dt).tolist(),
                "px": trajectory.states[::every, 0].tolist(),
                "py": trajectory.states[::every, 1].tolist(),
                "h": [None if not math.isfinite(v) else v for v in trajectory.h[::every].tolist()],
                "clearance": trajectory.clearance[::every].tolist(),
            }
            closest = int(np.argmin(trajectory.clearance))
            which = int(np.searchsorted(trajectory.observation_ticks, closest, side="right")) - 1
            observation = trajectory.observations[max(which, 0)]
            result["snapshot"] = {  # the observation in force at the closest approach (for the figures)
                "occupancy": observation.occupancy,
                "centre": observation.centre.tolist(),
                "resolution": observation.resolution,
                "time": observation.time,
                "position": trajectory.states[closest, :2].tolist(),
            }
        return result


def sensor_for(spec: EvaluationSpec, filter_name: str, models: Mapping[str, LearnedModel]) -> Sensor:
    """The sensor a filter observes with: a learned filter's checkpoint observation; for the
    others the spec's cells and resolution, else the first checkpoint's (given even when its
    filter does not run, so an oracle-only run sees what the learned ones saw)."""
    options = spec.sensor
    learned = METHODS[parse_label(filter_name)[0]].filter  # `orn+sdf_mpc@N10` observes as `orn` does
    if learned in LEARNED:
        cells, resolution = models[learned].observation.shape, models[learned].observation.resolution
    elif options.cells is not None and options.resolution is not None:
        cells, resolution = (options.cells, options.cells), options.resolution
    elif models:
        observation = next(iter(models.values())).observation
        cells, resolution = observation.shape, observation.resolution
    else:
        raise EvaluationError(
            f"filter {filter_name!r} needs the observation size: set sensor.cells and sensor.resolution in the "
            "spec, or give a checkpoint (--checkpoint), whose observation it then uses"
        )
    return Sensor(
        cells=(int(cells[0]), int(cells[1])),
        resolution=float(resolution),
        inflation=spec.robot_radius if options.inflation is None else options.inflation,
        fov_deg=options.fov_deg,
        range_m=math.inf if options.range_m is None else options.range_m,
        near_field_m=options.near_field_m,
        align=options.align,
    )


def _check_checkpoint(name: str, model: LearnedModel, dynamics: ControlAffineDynamics) -> None:
    if model.variant != name:
        raise EvaluationError(f"the checkpoint given for {name!r} is of variant {model.variant!r}")
    stored = model.dynamics
    if stored.name != dynamics.name or dict(stored.parameters) != dynamics.parameters():
        raise EvaluationError(
            f"the {name!r} checkpoint was trained for {stored.name} {dict(stored.parameters)}, "
            f"the spec simulates {dynamics.name} {dynamics.parameters()}"
        )
