"""The adaptive loop on devices and drops it was not tuned on.

`--family laptop` (the default) draws moved layouts of the paper laptop (masses x0.8-1.25,
centres of mass moved, rotor 1's radius x1-3), each released from rest at psi within +-40 deg,
theta and phi within +-35 deg, the lid at 5-60 deg, landing level within +-3 deg from 1-4 m.
`--family any` draws twin bodies of any layout: sizes x0.3-1.5 of the laptop's with their
own proportions, body masses in ratios of 0.05-0.8 to the base, rotors and lid of their own
sizes placed anywhere on the base, released at psi within +-60 deg, theta and phi within
+-40 deg, the lid at 5-80 deg, landing level within +-3 deg (lid at 5-80 deg) from 0.8-4 m.
Each drop that plans under the limits is flown `--runs` times with the realistic dispersions
and the adaptive controller. Drops the planner refuses are counted and skipped (their
refusal is printed). The last lines count the landings by how close each plan comes to the
singular set D = 0 (`PlanReport.min_abs_d`, the least |D|/|A n| along it), where the rotor
speeds grow as 1/D.

    python examples/unseen_drops.py --seed 77 --rotor-speed 3000 --cases 8
    python examples/unseen_drops.py --seed 20261224 --cases 8   # no speed limits
    python examples/unseen_drops.py --family any --seed 5 --cases 10 --runs 50
"""

import argparse
import math
import time
from dataclasses import dataclass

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


def draw_any_device(rng: np.random.Generator) -> Device:
    scale = rng.uniform(0.3, 1.5)
    length = 0.32 * scale * rng.uniform(0.6, 1.4)
    width = 0.22 * scale * rng.uniform(0.6, 1.4)
    height = 0.012 * scale * rng.uniform(0.5, 3.0)
    base_mass = 0.8 * scale**2 * rng.uniform(0.5, 2.0)

    def on_base() -> tuple[float, float, float]:
        return (
            length / 2 * rng.uniform(0.5, 1.5),
            width * rng.uniform(-0.1, 0.1),
            height * rng.uniform(-0.5, 0.5),
        )

    def near_hinge() -> float:
        return length * rng.uniform(-0.1, 0.1)

    lid_mass = base_mass * rng.uniform(0.1, 0.8)
    rotor1_mass = base_mass * rng.uniform(0.1, 0.4)
    rotor2_mass = base_mass * rng.uniform(0.05, 0.2)
    base = Box(base_mass, (length, width, height), on_base())
    rotor1 = Cylinder(
        rotor1_mass,
        0.12 * scale * rng.uniform(0.5, 1.5),
        0.006 * scale * rng.uniform(1.0, 3.0),
        on_base(),
    )
    rotor2 = Cylinder(
        rotor2_mass,
        0.012 * scale,
        0.06 * scale * rng.uniform(0.5, 1.5),
        (near_hinge(), width * rng.uniform(-0.1, 0.1), 0.0),
    )
    lid = Cylinder(
        lid_mass, width, 0.006 * scale, (near_hinge(), -width / 4 * rng.uniform(0.5, 1.5), 0.0)
    )
    return Device(base, rotor1, rotor2, lid)


@dataclass(frozen=True)
class Drops:
    """Where a family's drops are released and land (deg, m): psi and the tilts within +-,
    the lid between 5 deg and `lid`, the landing level within +-3 deg, from `height`."""

    psi: float
    tilt: float
    lid: float
    height: tuple[float, float]

    def draw(self, rng: np.random.Generator) -> Maneuver:
        def tilt(half: float) -> float:
            return math.radians(rng.uniform(-half, half))

        def lid() -> float:
            return math.radians(rng.uniform(5.0, self.lid))

        start = (tilt(self.psi), tilt(self.tilt), tilt(self.tilt), lid())
        end = (tilt(3.0), tilt(3.0), tilt(3.0), lid())
        return Maneuver(start=start, end=end, drop_height=rng.uniform(*self.height))


FAMILIES = {
    "laptop": (draw_device, Drops(psi=40.0, tilt=35.0, lid=60.0, height=(1.0, 4.0)).draw),
    "any": (draw_any_device, Drops(psi=60.0, tilt=40.0, lid=80.0, height=(0.8, 4.0)).draw),
}
"""Per family: how it draws a device and a drop."""

BANDS = (0.01, 0.02, 0.05)
"""Edges of the bands of the plans' least |D|/|A n| that the landings are counted by."""


def ends_d(dev: Device, m: Maneuver) -> float:
    """The smaller |D|/|A n| of the drop's two ends."""
    return min(abs(dev.margins(q[1], q[2], 0.0, 0.0)["d"]) for q in (m.start, m.end))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=77, help="seed of the devices and drops")
    ap.add_argument("--cases", type=int, default=8, help="drops that plan, to fly")
    ap.add_argument("--runs", type=int, default=100, help="Monte Carlo runs per drop")
    ap.add_argument(
        "--rotor-speed", type=float, default=None, help="rotor speed limit (rad/s); none if omitted"
    )
    ap.add_argument("--hinge-speed", type=float, default=60.0, help="hinge speed limit (rad/s)")
    ap.add_argument("--family", choices=sorted(FAMILIES), default="laptop", help="what to draw")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    limits = Limits(rotor_speed=a.rotor_speed, hinge_speed=a.hinge_speed)
    device_of, maneuver_of = FAMILIES[a.family]
    flown = refused = landed = 0
    # Per band of the ends' |D|/|A n|: runs landed, runs flown.
    bands = np.zeros((len(BANDS) + 1, 2), dtype=int)
    while flown < a.cases:
        dev, m = device_of(rng), maneuver_of(rng)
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
        near = ends_d(dev, m)
        closest = plan.report.min_abs_d
        bands[int(np.searchsorted(BANDS, closest, side="right"))] += (s.successes, s.runs)
        worst = np.degrees(s.abs_percentiles[-1]).round(3)
        print(
            f"drop {flown}: start {np.degrees(m.start).round(1)} deg, end "
            f"{np.degrees(m.end).round(1)} deg, {m.duration:.3f} s; peaks "
            f"{np.round(plan.report.peak_speeds, 0)} rad/s, |D|/|A n| {near:.3f} at the nearer "
            f"end, {closest:.3f} at least: {s.successes}/{s.runs} landed "
            f"({s.stopped} stopped in mid-fall), worst |e| of those that landed {worst} deg "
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
    edges = ("0", *(f"{b:g}" for b in BANDS), "1")
    for (ok, runs), lo, hi in zip(bands, edges[:-1], edges[1:]):
        if runs:
            print(f"  least |D|/|A n| in [{lo}, {hi}): {ok} of {runs} runs landed")


if __name__ == "__main__":
    main()
