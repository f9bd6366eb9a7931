"""Why a filter collided: each collision re-simulated and read against the HJ oracle.

For one collision run, every observation from the moment the obstacle that was hit
first shows in the window until the collision is replayed, and at the state where each
observation began we compare

- h: the filter's value (what the CBF-QP acted on),
- V: the oracle's converged HJ value of the *same* observation at the same state
  (what the observation allows: V < 0 means no control avoids the observed obstacles).

The first observation, in that order, that shows one of these decides the cause:

- ``visible_too_late``: V < 0 already at the first observation that shows the obstacle —
  no filter on this sensor could have saved the run;
- ``false_safe``: V < 0 while h ≥ 0 — the model calls a state safe from which the oracle
  says a collision cannot be avoided (the learned zero level lies beyond the true one);
- ``inside_margin``: h < 0 ≤ h + δ at the start of an observation while V ≥ 0, for a filter
  that subtracts a safety margin δ (h, what the filter acted on, is its model's h minus δ): the
  model agrees with the oracle that the state is safe, but it lies in the band the margin
  excludes, where the QP asks for a recovery ḣ ≥ k·(δ − h_model) that ω bounded often cannot
  give (the infeasible ticks are counted). Any nominal controller blind to δ can drive there;
  one that plans to its own distance constraint (SDF-MPC: d̂ ≥ its margin, blind to heading)
  keeps driving back into it (docs/evaluation.md, the MPC horizon sweep);
- ``began_below_zero``: h + δ < 0 at the start of an observation while V ≥ 0 — the model
  itself is too pessimistic there, and the QP, as above, often cannot recover;
- ``became_unsafe``: V < 0 and h < 0 at the start of an observation after ones with V ≥ 0 —
  both agree the state is lost; it was lost between two observations (the moving window
  revealed cells, or the QP could not hold h ≥ 0 under the previous one: see the infeasible
  ticks). For the oracle itself (h = V) every loss after the first observation reads so;
- ``undetected``: none of these — V ≥ 0 at every observation start (a discretisation effect
  of the oracle's grid, or a hit within one observation).

Besides the cause, each record keeps the raster of the cells around the hit: how many
cells the sensor marks occupied that the training costmaps' cell-centre rule leaves free;
over an MPC planner, also the replans under each observation that fell back to the last plan.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np

from orncbf.sim import Observation, Trajectory
from orncbf.sim.world import World, box_signed_distance

CAUSES = ("visible_too_late", "false_safe", "inside_margin", "began_below_zero", "became_unsafe", "undetected")


class ValueOracle(Protocol):
    """What the diagnosis needs of the oracle (`OracleCBF`): rebuild on an observation, read V."""

    def observe(self, observation: Observation) -> None: ...

    def value(self, state: np.ndarray) -> float: ...


@dataclass(frozen=True)
class ObservationReading:
    """h and V where one observation began."""

    time: float  # s
    h: float  # the filter's value at the state where this observation began
    oracle_value: float  # the oracle's V of the same observation at the same state
    infeasible_ticks: int  # ticks under this observation whose QP could not meet the constraint
    obstacle_visible: bool  # the obstacle that was hit has an occupied cell in this observation
    planner_fallbacks: int | None = None  # replans under this observation that fell back (None: no planner)


@dataclass(frozen=True)
class CollisionDiagnosis:
    """One collision run, read against the oracle."""

    set: str
    index: int
    filter: str
    cause: str
    collision_time: float  # s
    obstacle_visible_since: float | None  # s: the first observation that showed the obstacle hit
    decisive_time: float | None  # s: the observation that decided the cause
    began_below_zero_observations: int  # observations (since the obstacle showed) that began with h < 0
    inside_margin_observations: int  # of those, the ones that began in the margin band: h < 0 ≤ h + δ, V ≥ 0
    infeasible_ticks: int  # QP-infeasible ticks since the obstacle showed
    sensor_only_cells: int  # cells near the hit occupied by the sensor's rule, free by cell centre
    readings: tuple[ObservationReading, ...]
    planner_fallbacks: int | None = None  # the planner's fallback replans since the obstacle showed (None: none)

    def summary(self) -> dict[str, Any]:
        """The record without the per-observation series."""
        record = asdict(self)
        record.pop("readings")
        return record


def obstacle_hit(world: World, position: np.ndarray) -> World:
    """The one shape (disc or rectangle) nearest to `position`: the one a collision there hit."""
    p = np.asarray(position, dtype=np.float64)[:2]
    best: tuple[float, World] = (math.inf, World())
    for disc in world.discs:
        best = min(best, (float(np.hypot(*(p - disc[:2])) - disc[2]), World(discs=disc[None])), key=lambda b: b[0])
    for rectangle in world.rectangles:
        distance = float(box_signed_distance(p, rectangle[None])[0])
        best = min(best, (distance, World(rectangles=rectangle[None])), key=lambda b: b[0])
    return best[1]


def shows(observation: Observation, obstacle: World, inflation: float) -> bool:
    """Whether an occupied cell of `observation` lies within one cell of the obstacle (+ inflation)."""
    occupied = np.argwhere(observation.occupancy)
    if len(occupied) == 0:
        return False
    x0, y0 = observation.origin
    r = observation.resolution
    centres = observation.centre + np.stack([x0 + (occupied[:, 0] + 0.5) * r, y0 + (occupied[:, 1] + 0.5) * r], -1)
    return bool(np.any(obstacle.signed_distance(centres) <= inflation + r / math.sqrt(2.0)))


def sensor_only_cells(observation: Observation, world: World, position: np.ndarray, radius: float = 0.6) -> int:
    """Cells within `radius` of `position` that the observation marks occupied though their
    centre lies outside every obstacle (the training costmaps' rule would leave them free)."""
    h, w = observation.occupancy.shape
    x0, y0 = observation.origin
    r = observation.resolution
    i, j = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    centres = observation.centre + np.stack([x0 + (i + 0.5) * r, y0 + (j + 0.5) * r], -1)  # (H, W, 2)
    near = np.hypot(*(centres - np.asarray(position)[:2]).transpose(2, 0, 1)) <= radius
    free_by_centre = world.signed_distance(centres) > 0
    return int(np.sum(observation.occupancy & free_by_centre & near))


def diagnose(
    trajectory: Trajectory,
    world: World,
    oracle: ValueOracle,
    *,
    set_name: str,
    index: int,
    filter_name: str,
    dt: float,
    inflation: float = 0.0,
    margin: float = 0.0,
    fallback_times: Sequence[float] | None = None,
) -> CollisionDiagnosis:
    """Read one collision run (simulated with `keep_observations=True`) against the oracle;
    `margin`: the δ the filter subtracted from its model's h; `fallback_times` (s): the replans
    of the run's planner that fell back, if it ran over one."""
    if trajectory.outcome != "collision":
        raise ValueError(f"{set_name}/{index} with {filter_name} ended {trajectory.outcome}, not in a collision")
    if len(trajectory.observations) != len(trajectory.observation_ticks):
        raise ValueError("simulate the run with keep_observations=True")
    hit = obstacle_hit(world, trajectory.states[-1])
    ticks = [*trajectory.observation_ticks.tolist(), len(trajectory.h)]
    # a fallback at time t belongs to the observation in force at its tick (floor, not round: t = tick·dt)
    fallback_ticks = None if fallback_times is None else np.floor(np.asarray(fallback_times) / dt + 1e-6)
    readings: list[ObservationReading] = []
    for k, observation in enumerate(trajectory.observations):
        start, end = int(ticks[k]), int(ticks[k + 1])
        visible = shows(observation, hit, inflation)
        if not visible and not readings:
            continue  # before the obstacle showed: nothing to read yet
        state = trajectory.states[start]
        oracle.observe(observation)
        readings.append(
            ObservationReading(
                time=start * dt,
                h=float(trajectory.h[start]) if start < len(trajectory.h) else math.nan,
                oracle_value=oracle.value(state),
                infeasible_ticks=int(np.sum(~trajectory.feasible[start:end])),
                obstacle_visible=visible,
                planner_fallbacks=None
                if fallback_ticks is None
                else int(np.sum((fallback_ticks >= start) & (fallback_ticks < end))),
            )
        )
    cause, decisive = classify(readings, margin)
    last = trajectory.observations[-1]
    return CollisionDiagnosis(
        set=set_name,
        index=index,
        filter=filter_name,
        cause=cause,
        collision_time=(len(trajectory.states) - 1) * dt,
        obstacle_visible_since=readings[0].time if readings else None,
        decisive_time=decisive,
        began_below_zero_observations=sum(r.h < 0 for r in readings),
        inside_margin_observations=sum(r.h < 0 <= r.h + margin and r.oracle_value >= 0 for r in readings),
        infeasible_ticks=sum(r.infeasible_ticks for r in readings),
        sensor_only_cells=sensor_only_cells(last, world, trajectory.states[-1]),
        readings=tuple(readings),
        planner_fallbacks=None if fallback_ticks is None else sum(r.planner_fallbacks or 0 for r in readings),
    )


def classify(readings: Sequence[ObservationReading], margin: float = 0.0) -> tuple[str, float | None]:
    """The cause (one of CAUSES) and the time of the observation that decided it; `margin`: the
    δ that the filter's h (the readings' h) has subtracted from its model's."""
    for k, reading in enumerate(readings):
        if reading.oracle_value < 0 and k == 0:
            return "visible_too_late", reading.time
        if reading.oracle_value < 0 and reading.h >= 0:
            return "false_safe", reading.time
        if reading.h < 0 <= reading.h + margin and reading.oracle_value >= 0:
            return "inside_margin", reading.time
        if reading.h < 0 <= reading.oracle_value:
            return "began_below_zero", reading.time
        if reading.oracle_value < 0 and reading.h < 0:
            return "became_unsafe", reading.time
    return "undetected", None


def cause_counts(diagnoses: Sequence[CollisionDiagnosis]) -> dict[str, int]:
    """How many collisions each cause decided (every cause listed, zeros included)."""
    counts = Counter(d.cause for d in diagnoses)
    return {cause: counts.get(cause, 0) for cause in CAUSES}
