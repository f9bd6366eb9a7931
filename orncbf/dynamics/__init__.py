"""Robot models in control-affine form (numpy-only; `orncbf.hj_integrator` precomputes f and g for the HJ solve)."""

from orncbf.dynamics.base import ControlAffineDynamics, StateDim, SymmetryRole
from orncbf.dynamics.double_integrator import DoubleIntegrator2D
from orncbf.dynamics.dubins import DubinsCar
from orncbf.dynamics.registry import (
    BUILTIN,
    DynamicsError,
    dynamics_name,
    import_refusal,
    make_dynamics,
    resolve_class,
)

__all__ = [
    "BUILTIN",
    "ControlAffineDynamics",
    "DoubleIntegrator2D",
    "DubinsCar",
    "DynamicsError",
    "StateDim",
    "SymmetryRole",
    "dynamics_name",
    "import_refusal",
    "make_dynamics",
    "resolve_class",
]
