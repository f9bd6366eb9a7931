import sys
import textwrap

import jax.numpy as jnp
import numpy as np
import pytest

from orncbf.dynamics import DoubleIntegrator2D, DubinsCar, DynamicsError, dynamics_name, make_dynamics
from tests.orncbf.reference_hj_dynamics import HJDynamics


def random_states(dynamics, count, rng):
    states = rng.uniform(-3, 3, size=(count, dynamics.state_dim))
    for i, dim in enumerate(dynamics.states[2:], start=2):
        states[:, i] = rng.uniform(dim.lower, dim.upper, size=count)
    return states


@pytest.mark.parametrize("dynamics", [DubinsCar(), DoubleIntegrator2D()])
def test_numpy_and_jax_forms_agree(dynamics):
    states = random_states(dynamics, 50, np.random.default_rng(0))
    controls = np.random.default_rng(1).uniform(
        dynamics.control_lower, dynamics.control_upper, (50, dynamics.control_dim)
    )
    expected = dynamics(states, controls)
    got = np.asarray(dynamics(jnp.asarray(states), jnp.asarray(controls), jnp))
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    assert dynamics.g(states).shape == (50, dynamics.state_dim, dynamics.control_dim)


def test_dubins_car_is_paper_eq_13():
    car = DubinsCar()
    x = np.array([0.3, -0.2, 0.7])
    np.testing.assert_allclose(car(x, np.array([0.4])), [np.cos(0.7), np.sin(0.7), 0.4])
    assert car.periodic_dims == (2,)
    assert car.turning_radius == pytest.approx(2.0)
    np.testing.assert_allclose((car.control_lower, car.control_upper), ([-0.5], [0.5]))


def test_double_integrator_speed_limit_narrows_the_control_box():
    robot = DoubleIntegrator2D()
    states = np.array([[0, 0, 2.0, -2.0], [0, 0, 1.0, 0.0], [0, 0, -2.0, 2.0]])
    lo, hi = robot.control_bounds(states)
    np.testing.assert_allclose(lo, [[-1, 0], [-1, -1], [0, -1]])
    np.testing.assert_allclose(hi, [[0, 1], [1, 1], [1, 0]])


def test_hj_optimal_control_maximises_and_respects_the_speed_limit():
    hj_robot = HJDynamics(DoubleIntegrator2D())
    # The value grows with vx and vy: the maximiser wants +ax, +ay, but vx is at the limit.
    grad = jnp.array([0.0, 0.0, 1.0, 1.0])
    control, _ = hj_robot.optimal_control_and_disturbance(jnp.array([0.0, 0.0, 2.0, 0.5]), 0.0, grad)
    np.testing.assert_allclose(np.asarray(control), [0.0, 1.0])
    hj_car = HJDynamics(DubinsCar())
    control, _ = hj_car.optimal_control_and_disturbance(jnp.array([0.0, 0.0, 0.0]), 0.0, jnp.array([0.0, 0.0, -2.0]))
    np.testing.assert_allclose(np.asarray(control), [-0.5])


def test_adapters_of_equal_models_are_equal_so_hj_step_does_not_recompile():
    assert HJDynamics(DubinsCar()) == HJDynamics(DubinsCar())
    assert hash(HJDynamics(DubinsCar())) == hash(HJDynamics(DubinsCar()))
    assert HJDynamics(DubinsCar(speed=2.0)) != HJDynamics(DubinsCar())


def test_builtins_by_name_with_parameters():
    car = make_dynamics("dubins_car", {"speed": 2.0})
    assert isinstance(car, DubinsCar) and car.speed == 2.0
    assert dynamics_name(car) == "dubins_car"
    assert make_dynamics(dynamics_name(car), car.parameters()) == car


USER_MODULE = textwrap.dedent(
    """
    import numpy as np
    from orncbf.dynamics import ControlAffineDynamics, StateDim

    class Unicycle(ControlAffineDynamics):
        name = "unicycle"
        states = (StateDim("px", None, None, role="x"), StateDim("py", None, None, role="y"),
                  StateDim("theta", -np.pi, np.pi, periodic=True, role="heading"))
        control_names = ("v", "omega")

        def __init__(self):
            super().__init__([0.0, -1.0], [1.0, 1.0])

        def f(self, x, xp=np):
            return xp.zeros_like(x)

        def g(self, x, xp=np):
            c, s = xp.cos(x[..., 2]), xp.sin(x[..., 2])
            z, o = xp.zeros_like(c), xp.ones_like(c)
            return xp.stack([xp.stack([c, z], -1), xp.stack([s, z], -1), xp.stack([z, o], -1)], -2)

    class BadShapes(Unicycle):
        def g(self, x, xp=np):
            return xp.zeros((*x.shape, 1))

    class NotDynamics:
        pass
    """
)


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_robots.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "my_robots"
    sys.modules.pop("my_robots", None)


def test_user_dynamics_by_import_path(user_module):
    robot = make_dynamics(f"{user_module}:Unicycle")
    assert robot.state_names == ("px", "py", "theta")
    assert dynamics_name(robot) == f"{user_module}:Unicycle"
    np.testing.assert_allclose(robot(np.array([0, 0, 0.0]), np.array([1.0, 0.5])), [1, 0, 0.5])


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("bicycle", "unknown: use one of"),
        ("no_such_module_xyz:Car", "cannot import module"),
        ("{mod}:Missing", "has no attribute 'Missing'"),
        ("{mod}:NotDynamics", "must subclass"),
        ("{mod}:BadShapes", "expected an array of shape (3, 3, 2)"),
    ],
)
def test_bad_dynamics_are_refused_with_a_message(user_module, name, message):
    with pytest.raises(DynamicsError, match=None) as info:
        make_dynamics(name.format(mod=user_module))
    assert message in str(info.value)


def test_bad_parameters_name_the_field():
    with pytest.raises(DynamicsError, match="speed must be > 0"):
        make_dynamics("dubins_car", {"speed": -1})
    with pytest.raises(DynamicsError, match="unexpected keyword"):
        make_dynamics("double_integrator_2d", {"max_sped": 1})
