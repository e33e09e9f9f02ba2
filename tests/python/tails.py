"""The maneuver a replan at t0 flies: from a plan's state there (plus an offset) to its end."""

import numpy as np

import flatfall


def tail_maneuver(plan, t0, offset=(0.0, 0.0, 0.0, 0.0)):
    """The rest of `plan` after `t0` (s), starting `offset` (rad, on psi, theta, phi, theta3)
    off its posture there, with its rates and accelerations there and its own end data."""
    s = plan.sample(t0)
    m = plan.maneuver
    start = np.array([s.psi[0], s.theta[0], s.phi[0], s.theta3[0]]) + np.asarray(offset)
    return flatfall.Maneuver(
        duration=plan.duration - t0,
        start=start,
        end=m.end,
        start_rates=(s.yd[0, 0], s.yd[0, 1], s.rotor_speeds[0, 2]),
        end_rates=m.end_rates,
        start_accels=s.ydd[0, :2],
        end_accels=m.end_accels,
    )
