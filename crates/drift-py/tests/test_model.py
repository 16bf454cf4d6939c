"""The vehicle model: single and batched derivatives and steps, equilibria, properties."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from drift_rc import ParameterError, Tire, Vehicle, VehicleParams, drift_equilibria

SNOW = Tire.snow()


@pytest.fixture
def car():
    return Vehicle(VehicleParams.fullsize())


def test_spec_derivative_vector(car):
    # spec test vector: X = [-1, -11, 0, 1, 0, 0], delta 0.3, omega 20, snow.
    want = [1.0, 0.0, 0.0, 1.27039628909, 0.210852310378, 0.436956980021]
    for state in ([-1, -11, 0, 1, 0, 0], np.array([-1.0, -11, 0, 1, 0, 0]), (-1, -11, 0, 1, 0, 0)):
        got = car.derivative(state, 0.3, 20.0, tire=SNOW)
        assert got.dtype == np.float64 and got.shape == (6,)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert np.array_equal(car.derivative([-1, -11, 0, 1, 0, 0], 0.3, 20.0, tire="snow"), got)


def random_batch(n, seed=0):
    rng = np.random.default_rng(seed)
    states = np.column_stack(
        [
            rng.uniform(-20, 20, n),
            rng.uniform(-20, 20, n),
            rng.uniform(-4, 4, n),
            rng.uniform(-6, 6, n),
            rng.uniform(-6, 6, n),
            rng.uniform(-1, 1, n),
        ]
    )
    inputs = np.column_stack([rng.uniform(-0.4, 0.4, n), rng.uniform(-10, 50, n)])
    return states, inputs


def test_batched_equals_single(car):
    states, inputs = random_batch(200)
    d = car.derivative_batch(states, inputs, tire=SNOW)
    s = car.step_batch(states, inputs, tire=SNOW, dt=0.01, substeps=2)
    for i in range(len(states)):
        assert np.array_equal(d[i], car.derivative(states[i], *inputs[i], tire=SNOW))
        assert np.array_equal(s[i], car.step(states[i], *inputs[i], tire=SNOW, dt=0.01, substeps=2))


@pytest.mark.parametrize("n", [1, 3, 255, 256, 1001, 5000])
@pytest.mark.parametrize("substeps", [1, 3])
def test_step_batch_is_bit_identical_to_step(car, n, substeps):
    # Odd and even sizes, below and above the size that goes to the worker pool.
    states, inputs = random_batch(n, seed=n)
    s = car.step_batch(states, inputs, tire=SNOW, dt=0.02, substeps=substeps)
    loop = np.array([car.step(states[i], *inputs[i], tire=SNOW, dt=0.02, substeps=substeps) for i in range(n)])
    assert np.array_equal(s, loop)


def test_big_batches_equal_single_rows(car):
    # Parallel paths (derivative_batch goes to the pool from 1024 rows), non-contiguous input.
    states, inputs = random_batch(4099, seed=3)
    d = car.derivative_batch(states, inputs, tire=SNOW)
    assert np.array_equal(d, np.array([car.derivative(states[i], *inputs[i], tire=SNOW) for i in range(4099)]))
    fortran = np.asfortranarray(states)
    assert np.array_equal(car.derivative_batch(fortran, inputs, tire=SNOW), d)
    step = car.step_batch(states, inputs, tire=SNOW, dt=0.01)
    assert np.array_equal(car.step_batch(fortran, inputs[::1], tire=SNOW, dt=0.01), step)
    assert np.array_equal(car.step_batch(states[::2], inputs[::2], tire=SNOW, dt=0.01), step[::2])


def _child_step_batch(queue):
    car = Vehicle("fullsize")
    states, inputs = random_batch(1000)
    queue.put(car.step_batch(states, inputs, tire=SNOW, dt=0.01).tolist())


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_batches_work_in_a_forked_child(car):
    # The parent's worker pool has no threads in a forked child: the child builds its own.
    import multiprocessing

    states, inputs = random_batch(1000)
    want = car.step_batch(states, inputs, tire=SNOW, dt=0.01)  # starts the parent's pool
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child_step_batch, args=(queue,))
    child.start()
    got = queue.get(timeout=60)
    child.join(timeout=60)
    assert child.exitcode == 0
    assert np.array_equal(np.array(got), want)


def test_batch_dtypes_and_shapes(car):
    states, inputs = random_batch(7)
    for out in (
        car.derivative_batch(states, inputs, tire=SNOW),
        car.step_batch(states, inputs, tire=SNOW, dt=0.01),
    ):
        assert out.dtype == np.float64 and out.shape == (7, 6)
        assert out.flags.c_contiguous and out.flags.writeable
    # Lists, float32 and non-contiguous views are converted; the result is the same.
    ref = car.derivative_batch(states, inputs, tire=SNOW)
    assert np.array_equal(car.derivative_batch(states.tolist(), inputs.tolist(), tire=SNOW), ref)
    wide = np.zeros((7, 12))
    wide[:, ::2] = states
    assert np.array_equal(car.derivative_batch(wide[:, ::2], inputs, tire=SNOW), ref)
    f32 = car.derivative_batch(states.astype(np.float32), inputs, tire=SNOW)
    assert f32.dtype == np.float64 and f32.shape == (7, 6)
    # Empty batches are fine.
    assert car.step_batch(np.zeros((0, 6)), np.zeros((0, 2)), tire=SNOW, dt=0.01).shape == (0, 6)
    # The inputs are not modified.
    s0, u0 = states.copy(), inputs.copy()
    car.step_batch(states, inputs, tire=SNOW, dt=0.01)
    assert np.array_equal(states, s0) and np.array_equal(inputs, u0)


@pytest.mark.parametrize(
    ("states", "inputs"),
    [
        (np.zeros((3, 5)), np.zeros((3, 2))),
        (np.zeros((3, 6)), np.zeros((3, 3))),
        (np.zeros((3, 6)), np.zeros((4, 2))),
        (np.zeros(6), np.zeros(2)),
        (np.zeros((2, 3, 6)), np.zeros((2, 2))),
    ],
)
def test_wrong_batch_shapes_raise_value_error(car, states, inputs):
    with pytest.raises(ValueError, match="shape|rows"):
        car.derivative_batch(states, inputs, tire=SNOW)
    with pytest.raises(ValueError, match="shape|rows"):
        car.step_batch(states, inputs, tire=SNOW, dt=0.01)


@pytest.mark.parametrize("state", [[0.0] * 5, np.zeros(7), np.zeros((2, 6)), []])
def test_wrong_state_length_raises_value_error(car, state):
    with pytest.raises(ValueError, match="state"):
        car.derivative(state, 0.0, 0.0, tire=SNOW)


def test_bad_step_arguments_are_parameter_errors(car):
    with pytest.raises(ParameterError, match="`dt`") as info:
        car.step(np.zeros(6), 0.0, 0.0, tire=SNOW, dt=0.0)
    assert info.value.field == "dt"
    with pytest.raises(ParameterError, match="`substeps`"):
        car.step_batch(np.zeros((1, 6)), np.zeros((1, 2)), tire=SNOW, dt=0.01, substeps=0)


def test_keywords_are_keyword_only(car):
    with pytest.raises(TypeError):
        car.derivative(np.zeros(6), 0.0, 0.0, SNOW)
    with pytest.raises(TypeError):
        car.step(np.zeros(6), 0.0, 0.0, tire=SNOW)  # dt is required


def test_snow_r10_equilibrium():
    eqs = drift_equilibria(10.0, -3.0 * math.pi / 8.0, tire=SNOW)
    assert len(eqs) == 1
    eq = eqs[0]
    assert eq["wheel_speed"] == pytest.approx(32.27735, abs=1e-5)
    assert eq["speed"] == pytest.approx(3.4523, abs=1e-4)
    assert eq["steering"] == pytest.approx(0.12732, abs=1e-5)
    assert eq["stable"] is True
    assert eq["yaw_rate"] == pytest.approx(eq["speed"] / 10.0)
    assert len(eq["eigenvalues"]) == 3 and all(e["re"] < 0 for e in eq["eigenvalues"])
    assert Vehicle("fullsize").drift_equilibria(10.0, -3.0 * math.pi / 8.0, tire="snow") == eqs


def test_rc10_one_metre_drift():
    eqs = drift_equilibria(1.0, -1.2, tire="rc_floor", vehicle="rc10")
    drift = next(e for e in eqs if e["steering"] > 0)
    assert drift["speed"] == pytest.approx(1.156, abs=1e-3)


def test_equilibrium_holds_the_circle_open_loop(car):
    eq = drift_equilibria(10.0, -3.0 * math.pi / 8.0, tire=SNOW)[0]
    yaw = math.pi / 2 + 3 * math.pi / 8
    states = np.array([[10.0, 0.0, yaw, 0.0, eq["speed"], eq["yaw_rate"]]])
    inputs = np.array([[eq["steering"], eq["wheel_speed"]]])
    for _ in range(1000):
        states = car.step_batch(states, inputs, tire=SNOW, dt=0.01)
    assert math.hypot(states[0, 0], states[0, 1]) == pytest.approx(10.0, abs=1e-3)


positive = st.floats(min_value=1e-3, max_value=1e4, allow_nan=False)


@settings(max_examples=200)
@given(
    mass=positive,
    yaw_inertia=positive,
    lf=st.floats(0.05, 5.0),
    lr=st.floats(0.05, 5.0),
    radius=st.floats(0.01, 1.0),
    cg_height=st.floats(0.0, 2.0),
    b=st.floats(0.1, 20.0),
    c=st.floats(0.1, 2.0),
    d=st.floats(0.05, 1.5),
    state=arrays(np.float64, 6, elements=st.floats(-100, 100)),
    steering=st.floats(-0.6, 0.6),
    wheel_speed=st.floats(-200, 200),
)
def test_derivative_is_finite_for_valid_parameters(
    mass, yaw_inertia, lf, lr, radius, cg_height, b, c, d, state, steering, wheel_speed
):
    assume(cg_height * d < min(lf, lr))
    params = VehicleParams(
        mass=mass, yaw_inertia=yaw_inertia, lf=lf, lr=lr, wheel_radius_front=radius,
        wheel_radius_rear=radius, cg_height=cg_height, gravity=9.81,
    )
    car = Vehicle(params)
    tire = Tire.pacejka(b, c, d)
    out = car.derivative(state, steering, wheel_speed, tire=tire)
    assert np.all(np.isfinite(out))
    # The kinematic rows are the state's velocities.
    assert np.array_equal(out[:3], state[3:])


@given(mass=st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(float("inf"))))
def test_non_positive_mass_is_rejected(mass):
    d = VehicleParams.fullsize().to_dict() | {"mass": mass}
    with pytest.raises(ParameterError) as info:
        VehicleParams.from_dict(d)
    assert info.value.field == "mass"
