"""Closed-loop evaluation of safety filters (paper sec. V-C) on the simulator `orncbf.sim`.

`filters` is the registry of every method by name, with what each needs and how it is
built. Filters share `orncbf.sim.Filter`: ORN-/ON-CBF from a checkpoint (`learned`), the
ECBF and the Dubins SDF-CBF on the observed SDF and no filter (`sdf_filters`), the
per-observation HJ oracle (`oracle`). `scenarios` draws the seeded scenario sets, `runner` runs one
(scenario, filter), `metrics` summarises with Wilson intervals, `report` writes the
table and figures. The Ray driver is `pipelines.evaluation`.
"""

from orncbf.evaluation.filters import FILTERS, METHOD_NAMES, EvaluationError, validate_filters
from orncbf.evaluation.learned import LearnedSource
from orncbf.evaluation.metrics import run_record, summarise, wilson_interval
from orncbf.evaluation.runner import Evaluation
from orncbf.evaluation.scenarios import build_scenario
from orncbf.evaluation.sdf_filters import DubinsSDFCBF, ExponentialCBF, NoFilter

__all__ = [
    "FILTERS",
    "METHOD_NAMES",
    "DubinsSDFCBF",
    "Evaluation",
    "EvaluationError",
    "ExponentialCBF",
    "LearnedSource",
    "NoFilter",
    "build_scenario",
    "run_record",
    "summarise",
    "validate_filters",
    "wilson_interval",
]
