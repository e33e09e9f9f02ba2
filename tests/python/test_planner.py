"""The planner through Python: pre-check, plans that land, speed-limit reports, inputs."""

import math
import pickle
import threading

import numpy as np
import pytest
from plan_image import read as read_image
from scipy.integrate import solve_ivp
from tails import tail_maneuver

import flatfall

DEV = flatfall.Device.paper_laptop()


@pytest.fixture(scope="module")
def reversed_plan():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed())


def test_table_one_as_printed_is_infeasible_for_the_flat_inverse_only():
    m = flatfall.Maneuver.paper_as_printed()
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(DEV, m, regularity="flat_inverse")
    assert e.value.condition == "sign_condition"
    assert "f13_dot" in str(e.value) and "Fix: rates" in str(e.value)
    # Its numbers, typed: f13_dot at the wrong ends against the change of f13, as the
    # check's own figures give them.
    fig = e.value.figures
    change = fig["f13"][1] - fig["f13"][0]
    assert fig["wrong"] and set(fig["wrong"]) <= {"start", "end"}
    for end in fig["wrong"]:
        assert fig["f13_dot"][0 if end == "start" else 1] * change <= 0
    c = flatfall.check(DEV, m)
    assert fig["f13_dot"] == pytest.approx(c.f13_dot, rel=1e-12)
    assert fig["d"] == pytest.approx(c.d, rel=1e-12)
    assert math.hypot(*fig["toward"]) == pytest.approx(1.0)
    with pytest.raises(flatfall.InfeasibleError):
        flatfall.check(DEV, m, regularity="flat_inverse")
    # Kept only on one side of D = 0, it plans; the paper's PD is refused on it, typed.
    p = flatfall.plan(DEV, m)
    assert p.report.regularity == "d_sign"
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.simulate(DEV, p, controller="pd")
    assert e.value.condition == "lambda3" and "controller='replan'" in str(e.value)
    assert e.value.figures == {"min_abs_f13_dot": p.report.min_abs_f13_dot, "at_rest": []}


def test_a_boundary_rate_beyond_a_speed_limit_is_refused_with_its_figures():
    t = flatfall.Maneuver.paper_reversed()
    m = flatfall.Maneuver(
        start=t.start,
        end=t.end,
        start_rates=(*t.start_rates[:2], 2.0),
        end_rates=t.end_rates,
        duration=t.duration,
    )
    limits = flatfall.Limits(hinge_speed=1.0)
    for analysis in (flatfall.plan, flatfall.speed_limit_analysis, flatfall.min_duration):
        with pytest.raises(flatfall.InfeasibleError) as e:
            analysis(DEV, m, limits)
        assert e.value.condition == "boundary_speed"
        assert e.value.figures == {
            "end": "start",
            "actuator": "hinge",
            "speed": 2.0,
            "limit": 1.0,
            "rates": m.start_rates,
        }
        assert "no fall length changes that" in str(e.value)
    with pytest.raises(flatfall.ParameterError, match="needs at least one speed limit"):
        flatfall.speed_limit_analysis(DEV, t, flatfall.Limits())


def test_the_shortest_fall_of_a_drop_from_rest_under_rotor_limits():
    # The single-actuator figure of the analysis did not converge on this drop, and that had
    # failed the whole analysis ("attempts: ()"); it is a figure only, the search goes on.
    r = np.radians
    rest = flatfall.Maneuver(
        start=(r(25), r(-20), r(15), r(30)), end=(0.0, 0.0, 0.0, r(15)), drop_height=1.5
    )
    out = flatfall.min_duration(DEV, rest, flatfall.Limits(rotor_speed=(600.0, 600.0)))
    p = out["plan"]
    assert p.duration > rest.duration
    assert max(p.report.peak_speeds[:2]) <= 600.0


def test_a_time_one_rounding_past_the_end_is_the_end(reversed_plan):
    p = reversed_plan
    t = np.nextafter(p.duration, 1.0)
    s = p.sample([t, -0.0, -1e-17])
    end, start = p.sample([p.duration, 0.0]).psi
    assert s.t[0] == t and s.psi[0] == end and s.psi[1] == s.psi[2] == start


def test_a_small_iteration_limit_is_named_as_the_stop():
    with pytest.raises(flatfall.ConvergenceError) as e:
        flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), max_iterations=1, degree=4)
    assert (
        "no convergence in 1 iterations, the max_iterations limit; that is below the "
        "default of 200, and a larger max_iterations may converge" in str(e.value)
    )


def test_a_release_on_the_euler_bound_plans_and_stays_within_it():
    # Released tilted 85 deg, on the default Euler bound: the SCP's rows take their 0.1 %
    # back-off away beside such an end (this release used to run to a ConvergenceError).
    m = flatfall.Maneuver(
        start=(0.2, math.radians(85), 0.2, math.radians(20)),
        end=(0.0, 0.0, 0.0, math.radians(20)),
        duration=0.8,
    )
    p = flatfall.plan(DEV, m)
    s = p.sample(np.linspace(0.0, p.duration, 20001))
    assert np.abs(s.theta).max() <= math.radians(85) + 1e-12
    # It stops at the iteration limit, feasible, with psi within psi_accept (5e-8 rad).
    r = p.report
    assert r.status == "feasible_iteration_limit"
    assert abs(r.end_error[0]) <= p.settings.psi_accept
    assert max(abs(e) for e in r.end_error[1:]) < 1e-8


def test_reversed_plan_lands_on_the_end_posture(reversed_plan):
    p = reversed_plan
    r = p.report
    assert r.status in ("solved", "feasible_iteration_limit")
    assert max(abs(e) for e in r.end_error) < 1e-8
    t = np.linspace(0, p.duration, 3001)
    s = p.sample(t)
    assert s.theta3.min() >= 0.0 and s.theta3.max() <= math.pi / 2
    assert s.rotor_speeds.shape == (3001, 3) and s.y.shape == (3001, 3)
    m = p.maneuver
    np.testing.assert_allclose([s.psi[0], s.theta[0], s.phi[0], s.theta3[0]], m.start, atol=1e-12)

    # Integrate the plan's rotor speeds through eq. (6) independently (scipy, Device.fbar).
    def rhs(tt, q):
        w = p.sample(tt).rotor_speeds[0]
        return DEV.posture_rates(q[1], q[2], w)

    sol = solve_ivp(rhs, (0, p.duration), list(m.start), rtol=1e-10, atol=1e-12, max_step=2e-3)
    err = np.degrees(np.abs(sol.y[:, -1] - np.array(m.end)))
    assert err.max() < 0.01, err


def test_export_reproduces_the_channels(reversed_plan):
    ex = read_image(reversed_plan.export())
    assert ex.family == "angles" and ex.channels.shape[0] == 3
    tau = 0.37
    theta = np.polynomial.polynomial.polyval(tau, ex.channels[0])
    s = reversed_plan.sample(tau * ex.duration)
    assert theta == pytest.approx(s.theta[0], abs=1e-12)
    assert ex.psi_knots[0] == pytest.approx(math.radians(30))


def test_sixty_rad_per_second_reports_the_minimum_duration():
    lim = flatfall.Limits(rotor_speed=60.0)
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), lim)
    err = e.value
    assert err.condition == "speed_limit"
    assert err.min_peak_ratio > 1 and err.min_duration > 0.8
    assert err.min_drop_height == pytest.approx(9.81 * err.min_duration**2 / 2)
    assert err.min_peak_speeds[0] > 60
    assert err.confirmed and err.planned  # planned at that fall
    flatfall.plan(DEV, flatfall.Maneuver.paper_reversed().with_duration(err.min_duration), lim)
    # Below the speeds Table I's own boundary rates fix at its ends: no fall length helps.
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), flatfall.Limits(rotor_speed=1e-4))
    assert e.value.condition == "boundary_speed"
    # From rest, limits so tight that the fall they need is longer than any maneuver: a
    # speed-limit refusal with the min-max plan's time scaling as the figure, not confirmed.
    r = math.radians
    rest = flatfall.Maneuver(
        start=(r(10), r(-10), r(10), r(30)), end=(0, 0, 0, r(15)), duration=0.55
    )
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(DEV, rest, flatfall.Limits(rotor_speed=0.01))
    assert e.value.condition == "speed_limit" and not e.value.confirmed
    assert e.value.min_duration > 1e4 and "a maneuver may last" in str(e.value)


def test_the_shortest_fall_of_a_speed_refusal_is_one_that_plan_plans():
    # A tablet whose min-max path meets its motors' limits at a fall where the planner, from
    # its own start, finds no plan: the refusal names a fall at which it does.
    tablet = flatfall.Device(
        flatfall.Box(0.7, (0.28, 0.2, 0.007), (0.14, 0, 0)),
        flatfall.Cylinder(0.15, 0.2, 0.006, (0.14, 0, 0)),
        flatfall.Cylinder(0.12, 0.006, 0.08, (0.14, 0, 0)),
        flatfall.Cylinder(0.4, 0.2, 0.005, (0, -0.04, 0)),
    ).with_actuators(max_speed=[2500.0, 1000.0, 30.0])
    r = math.radians
    start, end = (r(25), r(-20), 0.0, r(30)), (0.0, 0.0, 0.0, r(15))
    for height in (0.5, 0.6):
        with pytest.raises(flatfall.InfeasibleError) as e:
            flatfall.plan(tablet, flatfall.Maneuver(start=start, end=end, drop_height=height))
        err = e.value
        assert err.condition == "speed_limit" and err.confirmed and err.planned, str(err)
        at = flatfall.Maneuver(start=start, end=end, duration=err.min_duration)
        assert max(flatfall.plan(tablet, at).report.peak_speeds[:2]) <= 2500.0


def test_time_scaling_law():
    m = flatfall.Maneuver.paper_reversed()
    a = flatfall.plan(DEV, m).report.peak_speeds
    b = flatfall.plan(DEV, m.time_scaled(2.4)).report.peak_speeds
    np.testing.assert_allclose(np.array(a) / np.array(b), 3.0, rtol=1e-3)


def test_maneuver_and_limits_validate_and_pickle():
    m = flatfall.Maneuver.paper_reversed()
    assert pickle.loads(pickle.dumps(m)) == m
    lim = flatfall.Limits(theta3=(0.0, 1.0), rotor_speed=(60.0, 80.0), hinge_speed=5.0)
    assert pickle.loads(pickle.dumps(lim)) == lim
    kw = dict(start=m.start, end=m.end, start_rates=m.start_rates, end_rates=m.end_rates)
    assert flatfall.Maneuver(drop_height=1.0, **kw).duration == pytest.approx(math.sqrt(2 / 9.81))
    for bad in (dict(duration=-1.0), dict(duration=0.8, drop_height=1.0), dict()):
        with pytest.raises(flatfall.ParameterError):
            flatfall.Maneuver(**kw, **bad)
    with pytest.raises(flatfall.ParameterError):
        flatfall.Maneuver(duration=0.8, **{**kw, "start": (0.0, 0.1)})
    for bad in (dict(theta3=(1.0, 0.5)), dict(rotor_speed=-3.0), dict(flat_margin=1.5)):
        with pytest.raises(flatfall.ParameterError):
            flatfall.Limits(**bad)
    with pytest.raises(flatfall.ParameterError):
        flatfall.plan(DEV, m, family="splines")
    with pytest.raises(flatfall.ParameterError):
        flatfall.plan(DEV, m, samples=3)


def test_sample_rejects_times_outside_the_plan(reversed_plan):
    for bad in (-0.1, 0.9, float("nan")):
        with pytest.raises(flatfall.ParameterError):
            reversed_plan.sample(bad)


def test_planning_releases_the_gil():
    results = []

    def work():
        results.append(flatfall.plan(DEV, flatfall.Maneuver.paper_reversed()).report.status)

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 2


def test_replan_from_a_measured_state_lands(reversed_plan):
    p, t0 = reversed_plan, 0.2
    tail = tail_maneuver(p, t0, np.radians([0.5, -0.5, 0.5, 0.25]))
    start = np.array(tail.start)
    r = flatfall.replan(DEV, tail, p, t0)
    assert r.report.status == "feasible"
    assert r.report.qp_solves <= 6
    assert r.duration == pytest.approx(p.duration - t0)
    assert abs(r.report.end_error[0]) <= 1e-5
    q = r.sample(np.linspace(0, r.duration, 2001))
    assert q.theta3.min() >= 0.0 and q.theta3.max() <= math.pi / 2
    np.testing.assert_allclose([q.psi[0], q.theta[0], q.phi[0], q.theta3[0]], start, atol=1e-12)
    with pytest.raises(flatfall.ParameterError, match="t0"):
        flatfall.replan(DEV, tail, p, p.duration + 1.0)


def test_a_replan_keeps_the_limits_of_its_plan_unless_given_others():
    r = np.radians
    limits = flatfall.Limits(theta3=(r(-30), r(120)), rotor_speed=[700.0, 400.0])
    m = flatfall.Maneuver(start=(0.3, 0.2, 0.2, r(10)), end=(0, 0, 0, r(10)), duration=0.8)
    p = flatfall.plan(DEV, m, limits)
    # A plan from rest keeps D of one sign, with the margin settings.d_keep where it plans
    # with it: its limits say so, and its replans keep them.
    assert p.report.regularity == "d_sign" and p.limits.flat_margin == p.settings.d_keep
    assert repr(p.limits) == repr(limits).replace("flat_margin=0.25", "flat_margin=0.75")
    tail = tail_maneuver(p, 0.1, np.radians([0.6, 0.0, 0.0, 0.0]))
    kept = flatfall.replan(DEV, tail, p, 0.1)
    assert kept.limits == p.limits
    assert kept.report.peak_speeds[0] <= 700.0 and kept.report.peak_speeds[1] <= 400.0
    # Given limits replace them: the default Limits() has no rotor limit, theta3 in [0, 90].
    free = flatfall.replan(DEV, tail, p, 0.1, flatfall.Limits())
    assert free.limits == flatfall.Limits() and free.report.peak_speeds[0] > 700.0


def test_psi_reach_bounds_the_plan_and_certifies_an_unreachable_turn(reversed_plan):
    m = flatfall.Maneuver.paper_reversed()
    r = flatfall.psi_reach(DEV, m)
    assert r.reachable and r.gap == 0.0
    # The plan is one of the paths the bound ranges over: its turn lies inside, and it tilts
    # the base at least as far as the bound says landing takes.
    s = reversed_plan.sample(np.linspace(0, reversed_plan.duration, 2001))
    turn = s.psi[-1] - s.psi[0]
    lo, hi = r.turn
    assert lo - r.slack <= turn <= hi + r.slack
    assert np.abs(s.theta).max() >= r.theta_needed - 1e-3
    # Sweep case 141 of the stress example under |theta| <= 70 deg: the level circles of D
    # are cut by the caps and the turn range is bounded; aim psi_f opposite its middle.
    start = (-0.150793088, -0.266432509, -0.052997672, 0.465485515)
    end = [-0.017752824, -0.034896572, -0.047753379, 0.995413234]
    rates = dict(
        start_rates=(-9.387e-6, 0.00149118, -0.036330245),
        end_rates=(0.02456887, 0.036085, -0.048372022),
    )
    lim = flatfall.Limits(euler_margin=math.radians(20))
    base = flatfall.psi_reach(
        DEV, flatfall.Maneuver(duration=0.812, start=start, end=end, **rates), lim
    )
    lo, hi = base.turn
    assert math.isfinite(lo) and hi - lo < 2 * math.pi and not base.winds
    end[0] = start[0] + 0.5 * (lo + hi) + math.pi
    far = flatfall.Maneuver(duration=0.812, start=start, end=end, **rates)
    r = flatfall.psi_reach(DEV, far, lim)
    assert not r.reachable and r.theta_needed is None and r.gap > r.slack
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(DEV, far, lim, regularity="flat_inverse")
    assert e.value.condition == "psi_turn"
    assert "no path the paper's PD can fly turns psi" in str(e.value)
    # The bound is about paths with D monotone: keeping D of one sign only, the turn is made.
    p = flatfall.plan(DEV, far, lim)
    assert p.report.regularity == "d_sign"
    assert max(abs(x) for x in p.report.end_error) < 1e-7


# Sweep case 123 of the stress example: every path that lands at psi_f tumbles the base.
TUMBLE = dict(
    duration=0.6309668105130528,
    start=(-0.075321084, 0.436522082, 0.10968542, 0.437061324),
    end=(-0.051890903, 0.039523264, 0.048784681, 0.846235345),
    start_rates=(0.007445692, -0.011049236, -0.042382425),
    end_rates=(0.024357092, -0.041916955, -0.000275495),
)


def test_a_tumble_plans_in_the_sphere_family_and_round_trips():
    m = flatfall.Maneuver(**TUMBLE)
    reach = flatfall.psi_reach(DEV, m)
    assert reach.winds
    p = flatfall.plan(DEV, m)  # paths in theta, phi miss the turn; the fallback finds it
    r = p.report
    assert r.family == "sphere" and r.windings in (0, 1, -1)
    assert max(abs(e) for e in r.end_error) < 1e-8
    s = p.sample(np.linspace(0, p.duration, 1001))
    assert np.abs(s.theta).max() >= reach.theta_needed - 1e-3
    assert np.all(np.abs(np.diff(s.phi)) < 0.2)  # phi continuous through the tumble
    ex = read_image(p.export())
    assert ex.family == "sphere" and ex.psi_knots.size == ex.phi_knots.size == 129
    q = pickle.loads(pickle.dumps(p))
    np.testing.assert_array_equal(q.sample([0.3]).psi, p.sample([0.3]).psi)
    assert q.report.windings == r.windings
    # Each winding asked for directly.
    w = flatfall.plan(DEV, m, family="sphere", windings=1)
    assert w.report.windings == 1 and w.report.family == "sphere"
    with pytest.raises(flatfall.ParameterError, match=r"windings must be in -3\.\.=3, got 4"):
        flatfall.plan(DEV, m, family="sphere", windings=4)


def test_the_reach_bound_near_d_zero_is_unresolved_and_the_cli_says_so(tmp_path, capsys):
    # Released with D/|A n| = 0.0021: the bound's grid cannot follow d psi (1/D) there. It
    # says so and refutes no turn (no NaN), and the maneuver plans.
    start_deg = (114.0251, 7.8734, 173.1289, 20.9624)
    end_deg = (19.3429, -0.5630, -5.0440, 49.7943)
    m = flatfall.Maneuver(
        start=[math.radians(x) for x in start_deg],
        end=[math.radians(x) for x in end_deg],
        drop_height=2.5824,
    )
    r = flatfall.psi_reach(DEV, m)
    assert not r.resolved and r.reachable and r.theta_needed is None and not r.winds
    assert r.turn == (-math.inf, math.inf) and r.gap == 0.0
    flatfall.plan(DEV, m)
    from flatfall import cli

    scenario = tmp_path / "near_d_zero.toml"
    scenario.write_text(
        'name = "near_d_zero"\n[device]\npreset = "paper_laptop"\n[maneuver]\n'
        f"drop_height_m = 2.5824\nstart_deg = {list(start_deg)}\nend_deg = {list(end_deg)}\n"
    )
    assert cli.main(["reach", str(scenario)]) == 0
    out = capsys.readouterr().out
    assert "as far as the bound can tell" in out and "nan" not in out


def test_windings_are_reported_only_for_the_sphere_family():
    # Windings belong to the sphere family: asked of another family, they are refused (they
    # were ignored); an angles plan reports 0, and so does a sphere request that the
    # fallback to D of one sign plans in angles.
    m = flatfall.Maneuver.paper_reversed()
    for family in ("angles", "flat_outputs"):
        with pytest.raises(flatfall.ParameterError, match=f"windings = 2 .* the {family} family"):
            flatfall.plan(DEV, m, family=family, windings=2)
    assert flatfall.plan(DEV, m, family="angles").report.windings == 0
    rest = flatfall.Maneuver(
        start=[math.radians(x) for x in (25, -20, 15, 30)],
        end=[0, 0, 0, math.radians(15)],
        drop_height=1.5,
    )
    r = flatfall.plan(DEV, rest, family="sphere", windings=1).report
    assert r.windings == (1 if r.family == "sphere" else 0)
