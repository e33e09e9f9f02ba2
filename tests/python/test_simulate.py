"""The closed loop through Python: the paper's PD and replanning."""

import math

import numpy as np
import pytest

import flatfall

DEV = flatfall.Device.paper_laptop()
ERR = tuple(math.radians(x) for x in (2.0, -2.0, 2.0, 1.0))


@pytest.fixture(scope="module")
def plan():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed())


def test_shapes_and_momentum_of_the_nominal_plant(plan):
    r = flatfall.simulate(DEV, plan)
    n = len(r.t)
    assert n == 801
    assert r.posture.shape == (n, 4) and r.rotor_speeds.shape == (n, 3)
    for k in ("commands", "flat_error", "momentum", "model_momentum"):
        assert getattr(r, k).shape == (n, 3)
    assert r.summary.peak_momentum < 1e-12
    assert r.summary.stopped is None


@pytest.mark.parametrize("controller", ["replan", "adaptive"])
def test_a_fall_the_sample_time_does_not_divide_lands_at_its_end(controller):
    # A 1 m drop lasts 0.45152 s: 451 samples of 1 ms and a last step of 0.52 ms, so the
    # record ends at the landing, not at the nearest whole sample (0.451 s).
    r = math.radians
    m = flatfall.Maneuver(
        start=(0.0, r(20), r(15), r(60)), end=(r(25), 0.0, 0.0, r(60)), drop_height=1.0
    )
    p = flatfall.plan(DEV, m)
    run = flatfall.simulate(DEV, p, controller=controller)
    assert len(run.t) == 453 and run.t[-2] == pytest.approx(0.451)
    assert run.t[-1] == m.duration == run.summary.t_end
    # Against the target: a replanned reference ends there too (ψ to the planner's tolerance).
    landed = run.posture[-1] - np.array(m.end)
    np.testing.assert_allclose(run.summary.final_error, landed, rtol=0, atol=1e-5)
    assert max(abs(x) for x in run.summary.final_error) < math.radians(0.1)


def test_a_sample_time_longer_than_the_default_replan_period_replans_every_sample(plan):
    # 30 ms samples: the default 25 ms period becomes one replan per sample (it was refused
    # as "replan period = 0.025", a value the caller never gave).
    for controller in ("replan", "adaptive"):
        run = flatfall.simulate(DEV, plan, controller=controller, dt=0.03)
        assert run.t[-1] == plan.duration and run.summary.replans > 0
    mc = flatfall.monte_carlo(DEV, plan, n=2, controller="replan", dt=0.03)
    assert not mc.stopped.any()
    with pytest.raises(flatfall.ParameterError, match=r"replan period = 0\.01: must be at least"):
        flatfall.simulate(DEV, plan, controller="replan", dt=0.03, replan_period=0.01)


def test_the_devices_motor_limits_bound_the_simulated_speeds():
    # The paper's PD from a 69 deg error commands far past the motors' 6000 and 1000 rad/s:
    # the plant's motors saturate there (they delivered 28548 and 18790 rad/s before) and the
    # controller, told of them by the device, scales its commands and says so.
    dev = DEV.with_actuators(max_speed=[6000.0, 1000.0, 100.0])
    p = flatfall.plan(dev, flatfall.Maneuver.paper_reversed())
    run = flatfall.simulate(dev, p, initial_error=(0.03, 1.2, 0.03, 0.02))
    assert np.all(np.abs(run.rotor_speeds) <= np.array([6000.0, 1000.0, 100.0]))
    assert run.summary.time_saturated > 0
    mc = flatfall.monte_carlo(dev, p, 4, controller="replan", dispersions="realistic")
    assert np.all(mc.peak_speeds <= np.array([6000.0, 1000.0, 100.0]))


def test_zero_error_pd_follows_theta_and_phi(plan):
    s = flatfall.simulate(DEV, plan).summary
    err = np.degrees(np.abs(s.final_error))
    assert err[1] < 1e-3 and err[2] < 1e-3, err
    # theta3 is not asserted: on Table I's slow ends lambda3 = -f13_dot ~ 1e-6 amplifies the
    # 1 kHz sampling error of y3 (docs/theory.md section 5); README reports the figure.
    assert all(math.isfinite(x) for x in s.final_error)


def test_zero_error_replanning_lands_every_angle(plan):
    s = flatfall.simulate(DEV, plan, controller="replan").summary
    assert max(abs(x) for x in s.final_error) < math.radians(0.1), s.final_error
    assert s.theta3_within_limits


def test_replanning_lands_where_the_paper_pd_cannot(plan):
    pd = flatfall.simulate(DEV, plan, initial_error=ERR).summary
    rp = flatfall.simulate(DEV, plan, controller="replan", initial_error=ERR).summary
    # The paper's PD corrects psi through lambda3 = -f13_dot: theta3 leaves its range.
    assert not pd.theta3_within_limits
    assert max(abs(x) for x in pd.theta3_range) > math.radians(90)
    assert rp.theta3_within_limits
    assert max(abs(x) for x in rp.final_error) < math.radians(0.1), rp.final_error
    assert rp.replans >= 5


def test_parameter_mismatch_is_reported(plan):
    heavier = flatfall.Device(
        base=flatfall.Box(0.84, (0.32, 0.22, 0.012), (0.16, 0.0, 0.0)),
        rotor1=DEV.rotor1,
        rotor2=DEV.rotor2,
        hinge=flatfall.Cylinder(0.3, 0.22, 0.006, (0.0, -0.055, 0.0)),
    )
    s = flatfall.simulate(DEV, plan, plant=heavier).summary
    assert s.peak_momentum < 1e-12  # the plant conserves its own momentum
    assert s.peak_model_momentum > 1e-3  # the model's momentum on the plant's motion does not


def test_lag_noise_and_limits_run_and_flag(plan):
    s = flatfall.simulate(
        DEV,
        plan,
        actuator_lag=0.002,
        sensor_noise=1e-5,
        seed=3,
        speed_limits=(4000.0, 200.0, 60.0),
    ).summary
    assert s.time_saturated > 0
    assert all(math.isfinite(x) for x in s.final_error)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(controller="lqr"),
        dict(dt=0.0),
        dict(dt=2.0),
        dict(kp=-1.0),
        dict(kv=float("nan")),
        dict(initial_error=(0.0, 0.1)),
        dict(sensor_noise=-1.0),
        dict(substeps=0),
    ],
)
def test_bad_arguments_raise_parameter_errors(plan, kwargs):
    with pytest.raises(flatfall.ParameterError):
        flatfall.simulate(DEV, plan, **kwargs)
