"""One worker's evaluation: the robot, the filters and their sensors, built once; then runs.

    evaluation = Evaluation(spec, {"orn": LearnedSource("runs/orn/best")}, filters=["orn", "ecbf", "none"])
    result = evaluation.run("in_domain", 3, "orn")     # {"record": {...}, "series": ... }

Each learned filter observes the world with its checkpoint's observation (cells,
resolution, robot-centred frame from the manifest), so the hypernetwork always sees
the d̄ it was trained on; the hand-designed filters, the oracle and no filter use the
spec's sensor (which defaults to the first checkpoint's observation).
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from orncbf.dynamics import ControlAffineDynamics, DoubleIntegrator2D, DubinsCar, make_dynamics
from orncbf.evaluation.methods import build_planner, parse_label, run_labels, split_method
from orncbf.evaluation.metrics import run_record
from orncbf.evaluation.scenarios import build_scenario
from orncbf.evaluation.sdf_filters import DubinsSDFCBF, ExponentialCBF, NoFilter
from orncbf.sim import Filter, Sensor, StallRule, nominal_controller, simulate
from orncbf.solver_settings import SolverSettings

if TYPE_CHECKING:
    from orncbf.evaluation.sdf_mpc import SDFMPC
    from schemas.evaluation import EvaluationSpec

LEARNED = ("orn", "on")
DEFAULT_ORACLE_NODES = {DubinsCar.name: (18,), DoubleIntegrator2D.name: (11, 11)}


class EvaluationError(ValueError):
    """Filters, checkpoints and spec that do not fit together."""


@dataclass(frozen=True)
class LearnedSource:
    """Where a learned filter's payloads come from: a checkpoint directory loaded in this
    process, or the base URL of a model server serving one (`server=True`, with the server's
    bearer `token` where it wants one; the command line reads it from the environment)."""

    uri: str
    server: bool = False
    token: str | None = field(default=None, repr=False)


@dataclass
class _Plugin:
    filter: Filter
    sensor: Sensor
    planner: SDFMPC | None = None  # the nominal controller, where it is an MPC planner


def source_manifest(source: LearnedSource) -> dict[str, Any]:
    """What the evaluation needs to know of a learned model: variant, dynamics, observation (and grid).

    A checkpoint's verified manifest (no tensors are loaded), or the server's /v1/model.
    """
    if source.server:
        from orncbf.client import ModelClient

        with ModelClient(source.uri, token=source.token) as client:
            info = client.model_info()
        dynamics = {"name": info["dynamics"]["name"], "parameters": info["dynamics"]["parameters"]}
        return {
            "variant": info["variant"],
            "dynamics": dynamics,
            "observation": info["observation"],
            "margin": info.get("margin"),  # the δ the server applies (None: 0)
        }
    from orncbf.checkpoint import read_manifest

    return read_manifest(source.uri)[1]


def validate_filters(
    filters: Sequence[str], dynamics: ControlAffineDynamics, learned: Mapping[str, Any], accepted: Sequence[str]
) -> None:
    """Every filter known, fitting the robot, and every learned filter given a checkpoint."""
    problems = []
    for name in filters:
        if name not in accepted:
            problems.append(f"{name!r} is not a filter (accepted: {', '.join(accepted)})")
        elif split_method(name)[0] in LEARNED and split_method(name)[0] not in learned:
            variant = split_method(name)[0]
            problems.append(f"{name!r} needs a checkpoint of variant {variant!r} (--checkpoint PATH)")
        elif split_method(name)[1] is not None and not isinstance(dynamics, DubinsCar):
            problems.append(f"{name!r} plans for dubins_car (the paper's ground robot); {dynamics.name} has no MPC")
        elif split_method(name)[1] is not None and importlib.util.find_spec("casadi") is None:
            problems.append(f"{name!r} needs CasADi: pip install 'orncbf[mpc]'")
        elif name == "ecbf" and not isinstance(dynamics, DoubleIntegrator2D):
            problems.append(f"'ecbf' is the double integrator's ECBF; {dynamics.name} uses 'sdf_cbf'")
        elif name == "sdf_cbf" and not isinstance(dynamics, DubinsCar):
            problems.append(f"'sdf_cbf' is the Dubins car's SDF-CBF; {dynamics.name} uses 'ecbf'")
    if len(set(filters)) != len(filters):
        problems.append(f"filters {list(filters)} name a filter twice")
    if problems:
        raise EvaluationError("filters: " + "; ".join(problems))


class Evaluation:
    """Filters and sensors for one spec, ready to run any (set, scenario, filter)."""

    def __init__(
        self, spec: EvaluationSpec, learned: Mapping[str, LearnedSource], filters: Sequence[str] | None = None
    ) -> None:
        from schemas.evaluation import FILTERS

        self.spec = spec
        self.dynamics = make_dynamics(spec.dynamics.name, dict(spec.dynamics.parameters))
        methods = tuple(filters or spec.filters)
        validate_filters(methods, self.dynamics, learned, FILTERS)
        self.filter_names = run_labels(methods, spec.mpc.horizons)  # a method with a planner once per horizon
        self.manifests = {name: source_manifest(learned[name]) for name in LEARNED if name in learned}
        for name, manifest in self.manifests.items():
            _check_checkpoint(name, manifest, self.dynamics)
        for name in self.filter_names:
            sensor_for(spec, name, self.manifests)  # every sensor resolves before anything is built
        self.sets = {s.name: s for s in spec.sets}
        self.nominal = nominal_controller(
            self.dynamics, spec.control.lqr_q, spec.control.lqr_r, spec.control.heading_gain
        )
        self.dt = 1.0 / spec.control.rate_hz
        self.plugins = {name: self._plugin(name, learned) for name in self.filter_names}

    # --- building ---------------------------------------------------------------------

    def _plugin(self, name: str, learned: Mapping[str, LearnedSource]) -> _Plugin:
        method, horizon = parse_label(name)
        filter_name, planner = split_method(method)
        if planner is not None:  # `filter+planner@N<horizon>`: the filter over the planner's u_ref
            plugin = self._plugin(filter_name, learned)
            assert isinstance(self.dynamics, DubinsCar) and horizon is not None
            control_rate = self.spec.control.rate_hz
            plugin.planner = build_planner(planner, self.dynamics, plugin.sensor, self.spec.mpc, horizon, control_rate)
            return plugin
        alpha = self.spec.control.alpha
        sensor = sensor_for(self.spec, name, self.manifests)
        if name in LEARNED:
            margin = learned_margin(self.spec, self.manifests[name])
            return _Plugin(learned_filter(name, self.dynamics, learned[name], alpha, margin), sensor)
        if name == "none":
            return _Plugin(NoFilter(self.dynamics), sensor)
        if name == "ecbf":
            assert isinstance(self.dynamics, DoubleIntegrator2D)
            return _Plugin(ExponentialCBF(self.dynamics, self.spec.control.ecbf_gains), sensor)
        if name == "sdf_cbf":
            assert isinstance(self.dynamics, DubinsCar)
            return _Plugin(DubinsSDFCBF(self.dynamics, alpha), sensor)
        assert name == "oracle"
        from orncbf.evaluation.oracle import OracleCBF

        options = self.spec.oracle
        nodes = options.nodes or self._checkpoint_nodes() or DEFAULT_ORACLE_NODES.get(self.dynamics.name)
        if nodes is None or len(nodes) != self.dynamics.state_dim - 2:
            raise EvaluationError(
                f"oracle.nodes = {nodes} must give {self.dynamics.state_dim - 2} node counts for the "
                f"non-positional states {list(self.dynamics.state_names[2:])}"
            )
        settings = SolverSettings(
            accuracy=options.accuracy,
            tolerance=options.tolerance,
            window=options.window,
            max_time=options.max_time,
            patch=options.patch,
        )
        oracle = OracleCBF(self.dynamics, sensor.cells, sensor.resolution, nodes, settings, alpha)
        return _Plugin(oracle, sensor)

    def _checkpoint_nodes(self) -> tuple[int, ...] | None:
        for manifest in self.manifests.values():
            if "grid" in manifest:
                return tuple(int(n) for n in manifest["grid"]["patch_shape"][2:])
        return None

    # --- running ----------------------------------------------------------------------

    def run(self, set_name: str, index: int, filter_name: str, keep_series: bool = False) -> dict[str, Any]:
        """One scenario with one filter: {"set", "index", "filter", "record", "series"?, "snapshot"?}."""
        scenario = build_scenario(self.spec, self.sets[set_name], index, self.dynamics)
        plugin = self.plugins[filter_name]
        if plugin.planner is not None:
            plugin.planner.reset()
        trajectory = simulate(
            scenario,
            self.dynamics,
            self.nominal if plugin.planner is None else plugin.planner,
            plugin.filter,
            plugin.sensor,
            filter_rate=self.spec.control.rate_hz,
            sensor_rate=self.spec.sensor.rate_hz,
            robot_radius=self.spec.robot_radius,
            stall=None if self.spec.stall is None else StallRule(self.spec.stall.speed, self.spec.stall.duration),
            keep_observations=keep_series,
        )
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


def sensor_for(spec: EvaluationSpec, filter_name: str, manifests: Mapping[str, Mapping[str, Any]]) -> Sensor:
    """The sensor a filter observes with: a learned filter's checkpoint observation; for the
    others the spec's cells and resolution, else the first checkpoint's (given even when its
    filter does not run, so an oracle-only run sees what the learned ones saw)."""
    options = spec.sensor
    learned = split_method(parse_label(filter_name)[0])[0]  # `orn+sdf_mpc@N10` observes as `orn` does
    if learned in LEARNED:
        observation = manifests[learned]["observation"]
    elif options.cells is not None and options.resolution is not None:
        observation = {"shape": [options.cells, options.cells], "resolution": options.resolution}
    elif manifests:
        observation = next(iter(manifests.values()))["observation"]
    else:
        raise EvaluationError(
            f"filter {filter_name!r} needs the observation size: set sensor.cells and sensor.resolution in the "
            "spec, or give a checkpoint (--checkpoint), whose observation it then uses"
        )
    return Sensor(
        cells=(int(observation["shape"][0]), int(observation["shape"][1])),
        resolution=float(observation["resolution"]),
        inflation=spec.robot_radius if options.inflation is None else options.inflation,
        fov_deg=options.fov_deg,
        range_m=math.inf if options.range_m is None else options.range_m,
        near_field_m=options.near_field_m,
    )


def learned_margin(spec: EvaluationSpec, manifest: Mapping[str, Any]) -> float:
    """The δ a learned filter subtracts from h: the spec's `margin` (`orncbf evaluate --margin`)
    where set, else the checkpoint's calibrated one (0 where it has none)."""
    from schemas.margin import margin_delta

    return spec.margin if spec.margin is not None else margin_delta(manifest)


def learned_filter(
    name: str, dynamics: ControlAffineDynamics, source: LearnedSource, alpha: float, margin: float = 0.0
) -> Filter:
    """An ORN-/ON-CBF filter whose payloads come from the checkpoint in-process or from the server,
    with h − `margin` (the server's δ is replaced by it)."""
    from orncbf.evaluation.learned import LearnedCBF, ModelPayloads

    if source.server:
        from orncbf.evaluation.remote import ServerPayloads

        payloads = ServerPayloads(source.uri, source.token, margin)
        return LearnedCBF(name, dynamics, payloads, alpha)
    from orncbf.checkpoint import load_checkpoint

    return LearnedCBF(name, dynamics, ModelPayloads(load_checkpoint(source.uri).model, margin), alpha)


def _check_checkpoint(name: str, manifest: Mapping[str, Any], dynamics: ControlAffineDynamics) -> None:
    variant = manifest.get("variant")
    if variant != name:
        raise EvaluationError(f"the checkpoint given for {name!r} is of variant {variant!r}")
    stored = manifest.get("dynamics", {})
    if stored.get("name") != dynamics.name or stored.get("parameters") != dynamics.parameters():
        raise EvaluationError(
            f"the {name!r} checkpoint was trained for {stored.get('name')} {stored.get('parameters')}, "
            f"the spec simulates {dynamics.name} {dynamics.parameters()}"
        )
