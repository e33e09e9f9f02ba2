"""The adaptive loop on devices and drops it was not tuned on.

Draws moved layouts of the paper laptop (masses x0.8-1.25, centres of mass moved, rotor 1's
radius x1-3), each released from rest at psi within +-40 deg, theta and phi within +-35 deg,
the lid at 5-60 deg, landing level within +-3 deg from 1-4 m. Each drop that plans under the
limits is flown `--runs` times with the realistic dispersions and the adaptive controller.
Drops the planner refuses are counted and skipped (their refusal is printed).

    python examples/unseen_drops.py --seed 77 --rotor-speed 3000 --cases 8
    python examples/unseen_drops.py --seed 20261224 --cases 8   # no speed limits
"""

import argparse
import math
import time

import numpy as np

import flatfall
from flatfall import Box, Cylinder, Device, Limits, Maneuver


def draw_device(rng: np.random.Generator) -> Device:
    def k() -> float:
        return rng.uniform(0.8, 1.25)

    return Device(
        Box(0.8 * k(), (0.32, 0.22, 0.012), (0.16 * k(), rng.uniform(-0.01, 0.01), 0.0)),
        Cylinder(
            0.2 * k(),
            0.12,
            0.006 * rng.uniform(1.0, 3.0),
            (0.16 * k(), 0.0, rng.uniform(-0.005, 0.005)),
        ),
        Cylinder(0.1 * k(), 0.012, 0.06, (rng.uniform(-0.02, 0.02), 0.0, 0.0)),
        Cylinder(0.3 * k(), 0.22, 0.006, (0.0, -0.05 * k(), 0.0)),
    )


def draw_maneuver(rng: np.random.Generator) -> Maneuver:
    def tilt(half: float) -> float:
        return math.radians(rng.uniform(-half, half))

    start = (tilt(40.0), tilt(35.0), tilt(35.0), math.radians(rng.uniform(5.0, 60.0)))
    end = (tilt(3.0), tilt(3.0), tilt(3.0), math.radians(rng.uniform(5.0, 60.0)))
    return Maneuver(start=start, end=end, drop_height=rng.uniform(1.0, 4.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=77, help="seed of the devices and drops")
    ap.add_argument("--cases", type=int, default=8, help="drops that plan, to fly")
    ap.add_argument("--runs", type=int, default=100, help="Monte Carlo runs per drop")
    ap.add_argument(
        "--rotor-speed", type=float, default=None, help="rotor speed limit (rad/s); none if omitted"
    )
    ap.add_argument("--hinge-speed", type=float, default=60.0, help="hinge speed limit (rad/s)")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    limits = Limits(rotor_speed=a.rotor_speed, hinge_speed=a.hinge_speed)
    flown = refused = landed = 0
    while flown < a.cases:
        dev, m = draw_device(rng), draw_maneuver(rng)
        try:
            plan = flatfall.plan(dev, m, limits)
        except flatfall.FlatfallError as e:
            refused += 1
            print(f"refused ({type(e).__name__}): {str(e)[:120]}")
            continue
        clock = time.perf_counter()
        s = flatfall.monte_carlo(
            dev, plan, a.runs, dispersions="realistic", controller="adaptive", seed=flown
        ).summary
        landed += s.successes
        worst = np.degrees(s.abs_percentiles[-1]).round(3)
        print(
            f"drop {flown}: start {np.degrees(m.start).round(1)} deg, end "
            f"{np.degrees(m.end).round(1)} deg, {m.duration:.3f} s; peaks "
            f"{np.round(plan.report.peak_speeds, 0)} rad/s, min |D|/|A n| "
            f"{plan.report.min_abs_d:.3f}: {s.successes}/{s.runs} landed, worst |e| {worst} deg "
            f"({time.perf_counter() - clock:.0f} s)"
        )
        for run in s.worst:
            if not run.success:
                print(
                    f"    run {run.index}: error {np.degrees(run.final_error).round(3)} deg, "
                    f"theta3 {np.degrees(run.theta3_range).round(2)} deg, {run.stop_reason}"
                )
        flown += 1
    print(f"{landed} of {a.runs * flown} runs landed on {flown} drops; {refused} drops refused")


if __name__ == "__main__":
    main()
