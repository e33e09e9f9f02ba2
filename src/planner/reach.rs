//! Which ψ turns any admissible path can make: a bound independent of the trajectory family.
//!
//! ψ is turned by the geometric phase of the path (docs/theory.md §5): with θ3 fixed, eq. (7)
//! gives dψ = f11 dθ + f12 dφ, a 1-form on the (θ, φ) plane. Two facts make the set of turns
//! that admissible paths reach computable:
//!
//! - D(θ, φ) = a · v with v = (cθ cφ, −cθ sφ, sθ) a unit vector (docs/theory.md §2): the level sets
//!   of D are circles on the sphere of v around the axis â = a/|a|. With polar angle χ
//!   (cos χ = â · v) and azimuth α around â, "D monotone" (ḟ13 keeps its sign, docs/theory.md §4)
//!   says χ is monotone along the path, and the Euler margin removes two caps |v_z| > cos m.
//! - Along a path the turn is additive over its pieces, so the largest turn from the start to
//!   the end is a dynamic programme over the levels χ_i from χ0 to χf: a radial step
//!   (α fixed) from one level to the next, then any move along the admissible arc of the new
//!   level. Per level that is one pass over the azimuth grid.
//!
//! θ3's share ∫ f13 dθ3 is bounded exactly: f13 = −c/D is monotone along the path, so
//! ∫ f13 dθ3 = [f13 θ3] − ∫ θ3 df13 with θ3 within its range. The time law does not enter
//! (without speed limits a path can be run at any pace), nor does the ḟ13 margin (it asks for
//! a pace of D, not for a geometry). Every path the planner can return therefore turns ψ by
//! an amount inside [`PsiReach::turn`]; a maneuver whose turn (ψf − ψ0 + 2πk for every k)
//! lies outside it has no admissible trajectory at all.

use core::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Vector3, Vector4};

use super::feasibility::check;
use super::refusal::Refusal;
use super::{Limits, Maneuver, PlanError};
use crate::device::Device;
use crate::sphere::SphereFrame;
use crate::trajectory::wrap_pi;

/// Levels between the end values of D.
const LEVELS: usize = 240;
/// Azimuth grid points per level.
const AZIMUTHS: usize = 1440;
/// A level circle that misses both caps and whose holonomy exceeds this (rad) can be wound
/// around any number of times: every turn is reachable.
const WINDING: f64 = 1e-9;
/// Allowance for the discretisation of the bound (rad, plus a fraction of the range): a
/// turn is declared unreachable only when it misses the computed range by more than this.
const SLACK_ABS: f64 = 1e-2;
const SLACK_REL: f64 = 2e-2;
/// Largest |v_z| = |sin θ| of an admissible grid point.
const POLE: f64 = 1.0 - 1e-9;

/// The range of ψ turns over every admissible path of a maneuver.
#[derive(Clone, Debug, PartialEq)]
pub struct PsiReach {
    /// Smallest and largest ψ(tf) − ψ(t0) (rad) over paths with D monotone between its end
    /// values, |θ| ≤ 90° − euler margin and θ3 within its range; (−∞, ∞) when a level circle
    /// of D can be wound around, or when the bound is not `resolved`.
    pub turn: (f64, f64),
    /// Whether the bound's grid follows the paths from end to end. Not where an end lies so
    /// near D = 0 that dψ (whose 1-form has 1/D, eq. 7) outruns the grid: the bound then
    /// refutes no turn (`turn` is (−∞, ∞), `theta_needed` None).
    pub resolved: bool,
    /// θ3's part of `turn` (rad): the range of ∫ f13 dθ3.
    pub hinge_share: (f64, f64),
    /// ψf − ψ0 (rad) as given; any multiple of 2π may be added to it.
    pub needed: f64,
    /// Distance (rad) from the nearest ψf − ψ0 + 2πk to `turn`; 0 if one lies inside.
    pub gap: f64,
    /// Allowance (rad) of the bound's discretisation: the turn is unreachable when `gap`
    /// exceeds it.
    pub slack: f64,
    /// The smallest bound on |θ| (rad) under which some admissible path makes the turn:
    /// every path that lands at ψf reaches |θ| ≥ this somewhere (to the grid's resolution,
    /// erring low); `None` when the turn lies outside the computed range.
    pub theta_needed: Option<f64>,
    /// Whether `theta_needed` is the tilt at which a whole level circle of D first lies
    /// within the bound: below it the circles are cut by the caps, and no path makes the
    /// turn; landing takes a tumble of the base round (part of) such a circle, along which ψ
    /// turns by several revolutions.
    pub winds: bool,
}

impl PsiReach {
    /// Whether some ψf − ψ0 + 2πk may be reachable (within the allowance).
    pub fn reachable(&self) -> bool {
        self.gap <= self.slack
    }
}

/// dψ along dv at v: f11 dθ + f12 dφ written in v (docs/theory.md §2 closed forms with
/// sφ = −v_y/cθ, cφ = v_x/cθ, cθ² = v_x² + v_y², dθ = dv_z/cθ,
/// dφ = (v_y dv_x − v_x dv_y)/cθ²).
fn psi_form(a: &Vector3<f64>, v: &Vector3<f64>, dv: &Vector3<f64>) -> f64 {
    let c2 = v[0] * v[0] + v[1] * v[1];
    let d = a.dot(v);
    ((a[0] * v[1] - a[1] * v[0]) * dv[2] - a[2] * (v[1] * dv[0] - v[0] * dv[1])) / (c2 * d)
}

/// One level χ_i of the programme.
struct Level {
    /// Admissible arcs as runs of azimuth indices (cyclic order).
    runs: Vec<Vec<usize>>,
    /// The run of each index, if admissible.
    run_of: Vec<Option<usize>>,
    /// ∫ dψ along the level from the first point of the index's run.
    potential: Vec<f64>,
    /// ∫ dψ along the azimuth from the previous level to this one.
    radial: Vec<f64>,
}

struct Grid<'a> {
    a: &'a Vector3<f64>,
    frame: SphereFrame,
    alpha0: f64,
    /// The largest admissible |θ| (rad).
    tilt_max: f64,
    /// (sin, cos) of α at the grid points and at the midpoints after them.
    alpha_sc: Vec<[(f64, f64); 2]>,
}

impl<'a> Grid<'a> {
    fn new(a: &'a Vector3<f64>, frame: SphereFrame, alpha0: f64, tilt_max: f64) -> Self {
        let h = TAU / AZIMUTHS as f64;
        let alpha_sc = (0..AZIMUTHS)
            .map(|j| {
                let x = alpha0 + h * j as f64;
                [x.sin_cos(), (x + 0.5 * h).sin_cos()]
            })
            .collect();
        Grid {
            a,
            frame,
            alpha0,
            tilt_max,
            alpha_sc,
        }
    }

    fn form_along(&self, chi: (f64, f64), alpha: (f64, f64)) -> (f64, f64) {
        let [v, dv, _] = self.frame.at(chi, alpha);
        (v[2], psi_form(self.a, &v, &dv))
    }

    fn form_across(&self, chi: (f64, f64), alpha: (f64, f64)) -> f64 {
        let [v, _, dv] = self.frame.at(chi, alpha);
        psi_form(self.a, &v, &dv)
    }

    /// ∫ dψ along the level χ from α to α + h (Simpson).
    fn along(&self, chi: f64, alpha: f64, h: f64) -> f64 {
        let c = chi.sin_cos();
        let g = |x: f64| self.form_along(c, x.sin_cos()).1;
        h / 6.0 * (g(alpha) + 4.0 * g(alpha + h / 2.0) + g(alpha + h))
    }

    /// Level χ (`prev`: the level before, for the radial steps); `None` when the whole
    /// circle is admissible and its holonomy lets a path wind around it.
    fn level(&self, chi: f64, prev: Option<f64>) -> Option<Level> {
        let h = TAU / AZIMUTHS as f64;
        let c = chi.sin_cos();
        // Value of the form (and v_z) at each grid point and midpoint of the level.
        let mut z = vec![0.0; AZIMUTHS];
        let mut g = vec![[0.0; 2]; AZIMUTHS];
        for (j, sc) in self.alpha_sc.iter().enumerate() {
            let (vz, g0) = self.form_along(c, sc[0]);
            z[j] = vz;
            g[j] = [g0, self.form_along(c, sc[1]).1];
        }
        let seg = |j: usize| h / 6.0 * (g[j][0] + 4.0 * g[j][1] + g[(j + 1) % AZIMUTHS][0]);
        // A point is admissible when the cap's edge lies within one azimuth step of it: a step
        // moves v by the arc sin χ · h, and |θ| (the latitude of v) by at most as much, so the
        // arcs cover the true ones and the range errs wide; never at the pole itself, where
        // the Euler angles fail. (A slack of sin χ · h in v_z instead of in |θ| once let the
        // level circles that pass within 5° of the pole count as inside an 85° bound: near the
        // pole v_z = sin θ hardly changes with θ, and 0.0044 in v_z is 3° in θ there.)
        let z_edge = (self.tilt_max + c.0.abs() * h)
            .min(FRAC_PI_2)
            .sin()
            .min(POLE);
        let mut ok: Vec<bool> = z.iter().map(|vz| vz.abs() <= z_edge).collect();
        // Whether the whole circle is admissible is decided exactly, not on the grid: its
        // largest |v_z| is |cos χ â_z| + sin χ |(e1_z, e2_z)|. A circle that only the grid's
        // allowance admits is cut at its steepest point, so that paths may run along all the
        // rest of it but not wind around it.
        if self.frame.steepest(chi) > self.tilt_max.sin() && ok.iter().all(|x| *x) {
            let j = (0..AZIMUTHS)
                .max_by(|&a, &b| z[a].abs().total_cmp(&z[b].abs()))
                .expect("the grid has points");
            ok[j] = false;
        }
        let mut potential = vec![0.0; AZIMUTHS];
        let mut runs = Vec::new();
        match ok.iter().position(|x| !x) {
            None => {
                let mut p = 0.0;
                for (j, slot) in potential.iter_mut().enumerate() {
                    *slot = p;
                    p += seg(j);
                }
                if p.abs() > WINDING {
                    return None;
                }
                runs.push((0..AZIMUTHS).collect());
            }
            Some(first_bad) => {
                let mut run: Vec<usize> = Vec::new();
                for k in 1..=AZIMUTHS {
                    let j = (first_bad + k) % AZIMUTHS;
                    if ok[j] {
                        potential[j] = run.last().map_or(0.0, |&p| potential[p] + seg(p));
                        run.push(j);
                    } else if !run.is_empty() {
                        runs.push(core::mem::take(&mut run));
                    }
                }
                if !run.is_empty() {
                    runs.push(run);
                }
            }
        }
        let mut run_of = vec![None; AZIMUTHS];
        for (r, run) in runs.iter().enumerate() {
            for &j in run {
                run_of[j] = Some(r);
            }
        }
        let radial = match prev {
            None => Vec::new(),
            Some(p) => {
                let dchi = chi - p;
                let (c0, cm) = (p.sin_cos(), (p + 0.5 * dchi).sin_cos());
                self.alpha_sc
                    .iter()
                    .map(|sc| {
                        let a = sc[0];
                        dchi / 6.0
                            * (self.form_across(c0, a)
                                + 4.0 * self.form_across(cm, a)
                                + self.form_across(c, a))
                    })
                    .collect()
            }
        };
        Some(Level {
            runs,
            run_of,
            potential,
            radial,
        })
    }
}

/// The largest s·(turn) (s = ±1) of a path from the start (azimuth index 0 of the first
/// level) to the end posture (azimuth `alphaf` on the last level) over the levels, and the
/// path: the azimuth index k_i at which it steps from level i − 1 to level i (i = 1..N),
/// moving along each level in between.
fn extreme(
    grid: &Grid,
    levels: &[Level],
    chif: f64,
    alphaf: f64,
    s: f64,
) -> Option<(f64, Vec<usize>)> {
    let mut value = vec![f64::NEG_INFINITY; AZIMUTHS];
    value[0] = 0.0;
    // Per level and run: the index the move along the level starts from.
    let mut starts: Vec<Vec<usize>> = Vec::with_capacity(levels.len());
    let best_of = |value: &[f64], level: &Level, run: usize| {
        level.runs[run]
            .iter()
            .map(|&j| (value[j] - s * level.potential[j], j))
            .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a })
    };
    let last = levels.len() - 1;
    for (i, level) in levels.iter().enumerate() {
        if i > 0 {
            for (j, v) in value.iter_mut().enumerate() {
                *v = match level.run_of[j] {
                    Some(_) if v.is_finite() => *v + s * level.radial[j],
                    _ => f64::NEG_INFINITY,
                };
            }
        }
        let bests: Vec<(f64, usize)> = (0..level.runs.len())
            .map(|r| best_of(&value, level, r))
            .collect();
        starts.push(bests.iter().map(|b| b.1).collect());
        if i == last {
            // The end posture lies between grid points jf and jf + 1.
            let step = TAU / AZIMUTHS as f64;
            let rel = (alphaf - grid.alpha0).rem_euclid(TAU);
            let jf = ((rel / step).floor() as usize).min(AZIMUTHS - 1);
            let run = level.run_of[jf]?;
            let pf = level.potential[jf]
                + grid.along(chif, grid.alpha0 + step * jf as f64, rel - step * jf as f64);
            let (best, from) = bests[run];
            if !best.is_finite() {
                return None;
            }
            // Back along the levels: level i's move ends where level i + 1's step is.
            let mut ks = vec![0; last];
            let mut k = from;
            for i in (1..=last).rev() {
                ks[i - 1] = k;
                k = starts[i - 1][levels[i - 1].run_of[k]?];
            }
            return Some((best + s * pf, ks));
        }
        for (j, v) in value.iter_mut().enumerate() {
            *v = level.run_of[j].map_or(f64::NEG_INFINITY, |r| bests[r].0 + s * level.potential[j]);
        }
    }
    None
}

/// The end data of a maneuver on the sphere of v.
struct Ends {
    frame: SphereFrame,
    chi: (f64, f64),
    alpha: (f64, f64),
}

impl Ends {
    fn new(dev: &Device, m: &Maneuver) -> Self {
        let frame = SphereFrame::of(dev);
        let (chi0, alpha0) = frame.chi_alpha(m.start[1], m.start[2]);
        let (chif, alphaf) = frame.chi_alpha(m.end[1], m.end[2]);
        Ends {
            frame,
            chi: (chi0, chif),
            alpha: (alpha0, alphaf),
        }
    }
}

/// What paths with a given bound on |θ| can do.
enum Turns {
    /// A level circle can be wound around: every turn is reachable.
    Any,
    /// Smallest and largest geometric turn (rad).
    Range(f64, f64),
    /// No admissible path joins the ends.
    None,
}

/// The LEVELS + 1 levels from χ0 to χf; `None` when one of them can be wound around.
fn levels(grid: &Grid, chi0: f64, chif: f64) -> Option<Vec<Level>> {
    let dchi = (chif - chi0) / LEVELS as f64;
    (0..=LEVELS)
        .map(|i| {
            let chi = chi0 + dchi * i as f64;
            grid.level(chi, (i > 0).then_some(chi - dchi))
        })
        .collect()
}

/// The geometric turns of paths with |θ| ≤ `theta_max`.
fn geometric_range(dev: &Device, ends: Ends, theta_max: f64) -> Turns {
    let (chi0, chif) = ends.chi;
    let (alpha0, alphaf) = ends.alpha;
    let grid = Grid::new(dev.an(), ends.frame, alpha0, theta_max);
    let Some(levels) = levels(&grid, chi0, chif) else {
        return Turns::Any;
    };
    let extremes =
        extreme(&grid, &levels, chif, alphaf, 1.0).zip(extreme(&grid, &levels, chif, alphaf, -1.0));
    let Some(((t_max, _), (t_min, _))) = extremes else {
        return Turns::None;
    };
    Turns::Range(-t_min, t_max)
}

/// Distance (rad) from the nearest ψf − ψ0 + 2πk to `turn` (0 inside, and 0 when the range
/// spans a whole turn).
fn gap_to(turn: (f64, f64), needed: f64) -> f64 {
    if turn.0.is_nan() {
        // No path joins the ends.
        return f64::INFINITY;
    }
    if turn.1 - turn.0 >= TAU {
        return 0.0;
    }
    let k = ((0.5 * (turn.0 + turn.1) - needed) / TAU).round();
    [k - 1.0, k, k + 1.0]
        .iter()
        .map(|k| {
            let x = needed + k * TAU;
            (turn.0 - x).max(x - turn.1).max(0.0)
        })
        .fold(f64::INFINITY, f64::min)
}

/// θ3's share ∫ f13 dθ3 of the turn, as a range: f13 = −c/D is monotone along the path, so
/// ∫ f13 dθ3 = [f13 θ3] − ∫ θ3 df13 lies between the values for θ3 at either end of its range.
fn hinge_share(dev: &Device, m: &Maneuver, limits: &Limits) -> (f64, f64) {
    let f13 = |q: &Vector4<f64>| -dev.c() / dev.d(q[1], q[2]);
    let (f0, ff) = (f13(&m.start), f13(&m.end));
    let ends = ff * m.end[3] - f0 * m.start[3];
    let (lo, hi) = limits.theta3;
    let (x, y) = (lo * (ff - f0), hi * (ff - f0));
    (ends - x.max(y), ends - x.min(y))
}

/// Bisection steps of [`PsiReach::theta_needed`] (its precision: the interval of |θ| bounds
/// over 2^12, under 0.03°).
const BISECTIONS: usize = 12;

/// The range of ψ turns that any admissible path of `m` can make (see the module docs),
/// and whether ψf − ψ0 (modulo 2π) lies in it. Runs the pre-check first.
pub fn psi_reach(dev: &Device, m: &Maneuver, limits: &Limits) -> Result<PsiReach, PlanError> {
    check(dev, m, limits)?;
    Ok(psi_reach_checked(dev, m, limits))
}

/// [`psi_reach`] of a maneuver that passed the pre-check (the planner's fallback, which ran
/// it once for the plan call).
pub(crate) fn psi_reach_checked(dev: &Device, m: &Maneuver, limits: &Limits) -> PsiReach {
    let hinge_share = hinge_share(dev, m, limits);
    let needed = m.end[0] - m.start[0];
    let range = |theta_max: f64| match geometric_range(dev, Ends::new(dev, m), theta_max) {
        Turns::Any => Some((f64::NEG_INFINITY, f64::INFINITY)),
        Turns::Range(t_min, t_max) => Some((t_min + hinge_share.0, t_max + hinge_share.1)),
        Turns::None => None,
    };
    let theta_limit = PI / 2.0 - limits.euler_margin;
    // The pre-check has the ends within the Euler bound, so some path joins them: when the
    // grid finds none, an end is too near D = 0 for it (see `PsiReach::resolved`).
    let full = range(theta_limit);
    let resolved = full.is_some();
    let turn = full.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let gap = gap_to(turn, needed);
    let slack = if turn.0.is_finite() {
        SLACK_ABS + SLACK_REL * (turn.1 - turn.0)
    } else {
        SLACK_ABS
    };
    // The smallest |θ| bound under which the turn is reachable: paths that stay closer to
    // level cannot make it (the arcs of the grid cover the true ones, so the figure errs low).
    let reaches = |theta_max: f64| range(theta_max).is_some_and(|t| gap_to(t, needed) == 0.0);
    let theta_needed = (resolved && gap == 0.0).then(|| {
        let mut lo = m.start[1].abs().max(m.end[1].abs());
        let mut hi = theta_limit;
        if reaches(lo) {
            return lo;
        }
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if reaches(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    });
    let winds = theta_needed.is_some_and(|t| range(t).is_some_and(|r| r.0.is_infinite()));
    PsiReach {
        turn,
        resolved,
        hinge_share,
        needed,
        gap,
        slack,
        theta_needed,
        winds,
    }
}

/// Levels between the end values of D at which [`tumble_windings`] takes the holonomy.
const WINDING_LEVELS: usize = 8;
/// Steps of the line integrals of [`tumble_windings`].
const WINDING_STEPS: usize = 2880;
/// Allowance (rad) of [`tumble_windings`]'s estimate of the turns of a winding.
const WINDING_SLACK: f64 = 0.05;
/// Largest number of windings [`tumble_windings`] considers either way.
const MAX_WINDINGS: i32 = 6;

/// ∫ dψ along the straight line from (χa, αa) to (χb, αb) in the sphere coordinates
/// (midpoint rule on [`WINDING_STEPS`] steps).
fn line_turn(a: &Vector3<f64>, frame: &SphereFrame, from: (f64, f64), to: (f64, f64)) -> f64 {
    let n = WINDING_STEPS as f64;
    let (dchi, dalpha) = ((to.0 - from.0) / n, (to.1 - from.1) / n);
    (0..WINDING_STEPS)
        .map(|k| {
            let x = k as f64 + 0.5;
            let [v, va, vc] = frame.at(
                (from.0 + dchi * x).sin_cos(),
                (from.1 + dalpha * x).sin_cos(),
            );
            psi_form(a, &v, &(vc * dchi + va * dalpha))
        })
        .sum()
}

/// The numbers of turns w of the azimuth α round â (α ending at αf + 2πw, counted from the
/// shorter way round) with which a tumble can land at ψf, fewest first; empty when no level
/// circle of D between the end values lies within the Euler bound (no path can wind).
///
/// A path that runs from the start's level to the end's going w times round turns ψ by about
/// the turn of the direct path plus w holonomies (the turn of one whole level circle) of the
/// levels it winds on: between w·H_min and w·H_max over the admissible levels between χ0 and
/// χf, give or take θ3's share. A winding is kept when some ψf − ψ0 + 2πk lies in that range.
/// This is an estimate that orders the planner's tries (the holonomy of these circles is tens
/// of radians), not a bound: [`psi_reach`] is the bound.
pub(crate) fn tumble_windings(dev: &Device, m: &Maneuver, limits: &Limits) -> Vec<i32> {
    let ends = Ends::new(dev, m);
    let (frame, a) = (ends.frame, dev.an());
    let (chi0, chif) = ends.chi;
    let (alpha0, alphaf) = ends.alpha;
    let tilt_max = (PI / 2.0 - limits.euler_margin).sin();
    let holonomies: Vec<f64> = (0..=WINDING_LEVELS)
        .map(|i| chi0 + (chif - chi0) * i as f64 / WINDING_LEVELS as f64)
        .filter(|chi| frame.steepest(*chi) <= tilt_max)
        .map(|chi| line_turn(a, &frame, (chi, 0.0), (chi, TAU)))
        .collect();
    if holonomies.is_empty() {
        return Vec::new();
    }
    let (h_min, h_max) = holonomies
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| {
            (lo.min(*h), hi.max(*h))
        });
    let direct = line_turn(
        a,
        &frame,
        (chi0, alpha0),
        (chif, alpha0 + wrap_pi(alphaf - alpha0)),
    );
    let hinge = hinge_share(dev, m, limits);
    let needed = m.end[0] - m.start[0];
    let mut windings: Vec<i32> = (-MAX_WINDINGS..=MAX_WINDINGS)
        .filter(|&w| {
            let (x, y) = (f64::from(w) * h_min, f64::from(w) * h_max);
            let lo = direct + x.min(y) + hinge.0 - WINDING_SLACK;
            let hi = direct + x.max(y) + hinge.1 + WINDING_SLACK;
            let k = ((lo - needed) / TAU).ceil();
            needed + k * TAU <= hi
        })
        .collect();
    windings.sort_by_key(|w| w.abs());
    windings
}

impl PsiReach {
    /// What the bound says of a maneuver the planner's family did not solve, for its error.
    pub(crate) fn explain(&self) -> String {
        let deg = f64::to_degrees;
        let bound = "by the geometric bound (planner::psi_reach)";
        match self.theta_needed {
            Some(t) if self.winds => format!(
                "{bound} landing takes a tumble: every admissible path that lands at psi_f reaches |theta| >= \
                 {:.1} deg, where the level circles of D close up, and goes round one",
                deg(t)
            ),
            Some(t) => format!(
                "{bound} every admissible path that lands at psi_f reaches |theta| >= {:.1} deg",
                deg(t)
            ),
            None => format!(
                "{bound} admissible paths turn psi by {:.1} to {:.1} deg: the turn to psi_f lies {:.2} deg \
                 beyond that range, within the bound's allowance of {:.2} deg, so it is at best marginal",
                deg(self.turn.0),
                deg(self.turn.1),
                deg(self.gap),
                deg(self.slack)
            ),
        }
    }
}

/// The error of a maneuver whose ψ turn no admissible path makes.
pub(crate) fn unreachable_error(r: &PsiReach, limits: &Limits) -> PlanError {
    PlanError::Infeasible(Box::new(Refusal::PsiTurn {
        reach: r.clone(),
        theta_bound: PI / 2.0 - limits.euler_margin,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::moved_laptop as moved;

    /// A whole level circle is admitted by its exact steepest point, not by the grid's
    /// allowance: with the bound 0.1° below the circle's steepest |θ| (well within the grid's
    /// 0.25° allowance there) it cannot be wound around, with the bound 0.1° above it can.
    /// The steepest point is checked against the grid's own values of v_z too.
    #[test]
    fn a_whole_circle_is_admitted_exactly() {
        for dev in [Device::paper_laptop(), moved()] {
            let frame = SphereFrame::of(&dev);
            let chi = frame.axis[2].acos() - 0.1;
            let (s, c) = chi.sin_cos();
            let steepest = frame.steepest(chi);
            let on_grid = (0..AZIMUTHS)
                .map(|j| {
                    let a = TAU * j as f64 / AZIMUTHS as f64;
                    frame.at((s, c), a.sin_cos())[0][2].abs()
                })
                .fold(0.0f64, f64::max);
            assert!(
                on_grid <= steepest && steepest - on_grid < 1e-5,
                "{on_grid} {steepest}"
            );
            let tilt = steepest.asin();
            let allowance = s * TAU / AZIMUTHS as f64;
            assert!(allowance > 0.2f64.to_radians(), "{allowance}");
            let a = *dev.an();
            let below = Grid::new(&a, frame, 0.0, tilt - 0.1f64.to_radians());
            let level = below
                .level(chi, None)
                .expect("a circle above the bound is cut");
            assert_eq!(level.runs.len(), 1);
            assert_eq!(level.runs[0].len(), AZIMUTHS - 1);
            let above = Grid::new(&a, frame, 0.0, tilt + 0.1f64.to_radians());
            assert!(above.level(chi, None).is_none(), "the circle winds");
        }
    }

    /// The holonomy of a level circle by the form in v equals ψ's turn by eq. (7) in (θ, φ)
    /// round the same circle (θ, φ from the sphere coordinates' own map). A maneuver whose
    /// ends lie near one level and whose ψf is the direct turn plus two holonomies keeps
    /// winding 2 (and 0 only if two holonomies are nearly whole turns); under an Euler bound
    /// below the circles' steepest tilt none is kept.
    #[test]
    fn windings_follow_the_holonomy_of_the_level_circles() {
        let dev = Device::paper_laptop();
        let frame = SphereFrame::of(&dev);
        let a = *dev.an();
        let (chi0, chif) = (1.455, 1.4553);
        let eq7 = |chi: f64, from: f64, to: f64| {
            let n = 20_000;
            let h = (to - from) / f64::from(n);
            (0..n)
                .map(|k| {
                    let p = frame.point(chi, from + (f64::from(k) + 0.5) * h);
                    let it = dev.input_transform(p.theta, p.phi).unwrap();
                    (it.f[0] * p.d[0][1] + it.f[1] * p.d[1][1]) * h
                })
                .sum::<f64>()
        };
        let holonomy = eq7(chi0, 0.0, TAU);
        let by_form = line_turn(&a, &frame, (chi0, 0.0), (chi0, TAU));
        assert!(holonomy.abs() > 10.0, "{holonomy}");
        assert!(
            (holonomy - by_form).abs() < 1e-6 * holonomy.abs(),
            "{holonomy} vs {by_form}"
        );
        let posture = |chi: f64, alpha: f64, psi: f64, t3: f64| {
            let p = frame.point(chi, alpha);
            Vector4::new(psi, p.theta, p.phi, t3)
        };
        let direct = line_turn(&a, &frame, (chi0, 0.3), (chif, 0.0));
        let mut m = Maneuver::paper_reversed();
        m.start = posture(chi0, 0.3, 0.0, 0.3);
        let twice = 2.0 * line_turn(&a, &frame, (chi0, 0.0), (chi0, TAU));
        m.end = posture(chif, 0.0, direct + twice, 0.6);
        let limits = Limits::default();
        let kept = tumble_windings(&dev, &m, &limits);
        assert!(kept.contains(&2), "{kept:?}");
        assert_eq!(
            kept.contains(&0),
            wrap_pi(twice).abs() < 0.1,
            "{kept:?} {twice}"
        );
        let steepest = frame.steepest(chi0);
        let steep = Limits {
            euler_margin: PI / 2.0 - steepest.asin() + 0.01,
            ..limits
        };
        assert!(tumble_windings(&dev, &m, &steep).is_empty());
    }

    #[test]
    fn the_form_in_v_is_eq_7() {
        for dev in [Device::paper_laptop(), moved()] {
            let a = *dev.an();
            for (th, ph, dth, dph) in [
                (0.3, -0.2, 0.7, -0.4),
                (-0.9, 1.1, -0.2, 0.5),
                (1.2, 2.5, 0.3, 0.9),
            ] {
                let it = dev.input_transform(th, ph).unwrap();
                let want = it.f[0] * dth + it.f[1] * dph;
                let (st, ct) = th.sin_cos();
                let (sp, cp) = ph.sin_cos();
                let v = Vector3::new(ct * cp, -ct * sp, st);
                // dv = ∂v/∂θ dθ + ∂v/∂φ dφ.
                let dv = Vector3::new(-st * cp, st * sp, ct) * dth
                    + Vector3::new(-ct * sp, -ct * cp, 0.0) * dph;
                let got = psi_form(&a, &v, &dv);
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                    "{got} vs {want}"
                );
            }
        }
    }

    /// The programme's extreme is the turn of an actual path: rebuild the path it chose and
    /// integrate ψ along it with eq. (7) in (θ, φ), a route independent of the form in v,
    /// of the grid's potentials and of the bookkeeping of the levels.
    #[test]
    fn the_extremes_are_turns_of_admissible_paths() {
        let m = Maneuver::paper_reversed();
        for dev in [Device::paper_laptop(), moved()] {
            let ends = Ends::new(&dev, &m);
            let (chi0, chif) = ends.chi;
            let (alpha0, alphaf) = ends.alpha;
            // Under |θ| ≤ 60° every level circle of Table I reversed is cut by the caps.
            let cap = 60f64.to_radians();
            let grid = Grid::new(dev.an(), ends.frame, alpha0, cap);
            let dchi = (chif - chi0) / LEVELS as f64;
            let levels = levels(&grid, chi0, chif).expect("no whole level circle under 60 deg");
            let step = TAU / AZIMUTHS as f64;
            for s in [1.0, -1.0] {
                let (value, ks) = extreme(&grid, &levels, chif, alphaf, s).unwrap();
                // The path's corners on the sphere: along level i from the corner where it
                // arrived to k_{i+1}, then across to level i + 1.
                let mut corners = vec![(chi0, alpha0)];
                for (i, &k) in ks.iter().enumerate() {
                    let chi = chi0 + dchi * i as f64;
                    let here = corners.last().unwrap().1;
                    let mut to = alpha0 + step * k as f64;
                    // Along the admissible arc: the short way round never crosses a cap here.
                    to = here + wrap_pi(to - here);
                    corners.push((chi, to));
                    corners.push((chi + dchi, to));
                }
                let here = corners.last().unwrap().1;
                corners.push((chif, here + wrap_pi(alphaf - here)));
                let mut turn = 0.0;
                let mut max_theta = 0.0f64;
                for w in corners.windows(2) {
                    let ((c0, a0), (c1, a1)) = (w[0], w[1]);
                    let pieces = 64;
                    let point = |x: f64| {
                        let [v, _, _] = grid.frame.at(
                            (c0 + (c1 - c0) * x).sin_cos(),
                            (a0 + (a1 - a0) * x).sin_cos(),
                        );
                        (v[2].asin(), (-v[1]).atan2(v[0]))
                    };
                    for p in 0..pieces {
                        let (x0, x1) = (p as f64 / pieces as f64, (p + 1) as f64 / pieces as f64);
                        let (t0, f0) = point(x0);
                        let (t1, f1) = point(x1);
                        let (tm, fm) = point(0.5 * (x0 + x1));
                        let it = dev.input_transform(tm, fm).unwrap();
                        let dphi = wrap_pi(f1 - f0);
                        turn += it.f[0] * (t1 - t0) + it.f[1] * dphi;
                        max_theta = max_theta.max(t1.abs());
                    }
                }
                let got = s * value;
                assert!(
                    (turn - got).abs() <= 1e-3 * got.abs().max(1.0),
                    "programme {got} rad, path {turn} rad"
                );
                // The cap holds up to the one-step allowance of the grid.
                assert!(max_theta.sin() <= cap.sin() + step + 1e-9, "{max_theta}");
            }
        }
    }
}
