//! Transcription of a maneuver into coefficient space: the bases of the three channels (the
//! Hermite interpolant of the boundary data plus free polynomials, per family), the
//! constraint samples and quadrature nodes with their basis values, the ḟ13 (or D) margin
//! the path must keep, the warm start carried over from an earlier trajectory's tail, and
//! the trajectory of a set of coefficients.

use nalgebra::Vector3;

use crate::device::Device;
use crate::planner::feasibility::Precheck;
use crate::planner::{
    Limits, Maneuver, Objective, PlanError, PlanOptions, PlannerSettings, Regularity,
};
use crate::sphere::SphereFrame;
use crate::trajectory::{
    gauss_legendre, wrap_pi, Boundary, ChannelBasis, Family, Poly, Trajectory, PSI_PANELS,
};

/// How much shorter than the central difference's half-width the one-sided difference is
/// where the central one does not fit in [0, 1].
const ONE_SIDED_SHRINK: f64 = 1e-2;

/// The two times of the difference that gives the actuators' accelerations at τ: central, of
/// half-width `step` (in τ), where it fits in [0, 1] (error O(step²)); else one-sided from τ
/// into the interval with a hundredth of the step, so that its first-order error stays far
/// below the planner's back-off. (Clamping the central difference to [0, 1] had measured the
/// mean acceleration over [0, step] at τ = 0: from rest, where the accelerations peak at
/// the ends, 0.3 % under their value there, past an acceleration limit.)
pub(super) fn accel_stencil(step: f64, tau: f64) -> (f64, f64) {
    if tau - step >= 0.0 && tau + step <= 1.0 {
        (tau - step, tau + step)
    } else if tau + step <= 1.0 {
        (tau, tau + ONE_SIDED_SHRINK * step)
    } else {
        (tau - ONE_SIDED_SHRINK * step, tau)
    }
}

/// Basis values of one node: per channel, Hermite part and free functions as
/// (value, d/dt, d²/dt²).
pub(super) struct Node {
    pub(super) tau: f64,
    pub(super) weight: f64,
    pub(super) herm: [[f64; 3]; 3],
    pub(super) free: [Vec<[f64; 3]>; 3],
    /// The ḟ13 requirement at τ (constraint samples only; see `Problem::flat_required`).
    pub(super) need: f64,
}

/// The problem in coefficient space.
pub(super) struct Problem {
    pub(super) dev: Device,
    /// Sphere coordinates of the device (Sphere family).
    pub(super) frame: SphereFrame,
    pub(super) family: Family,
    pub(super) duration: f64,
    pub(super) bases: [ChannelBasis; 3],
    pub(super) offsets: [usize; 3],
    pub(super) nc: usize,
    pub(super) psi0: f64,
    pub(super) psi_target: f64,
    pub(super) limits: Limits,
    pub(super) objective: Objective,
    /// Actuators in the peak objective and their scales.
    pub(super) peak_scale: [Option<f64>; 3],
    /// The regularity kept (resolved): under [`Regularity::FlatInverse`] the margin rows hold
    /// ḟ13, under [`Regularity::DSign`] D/|A n|, times `flat_sign`, above
    /// [`Problem::flat_required`].
    pub(super) regularity: Regularity,
    pub(super) flat_sign: f64,
    /// Required |ḟ13| at the ends (fraction of the smaller end value, at most `flat_mid`)
    /// and in the middle (fraction of the mean rate |Δf13|/T), blended by (4τ(1 − τ))².
    pub(super) flat_end: f64,
    pub(super) flat_mid: f64,
    /// For a replan from the tail of an earlier trajectory at t0: the ḟ13 requirement is
    /// capped at `settings.cap_fraction` of what that trajectory has at the same time (net of
    /// the back-off), so that a replan never asks for more flat-map margin than its predecessor
    /// had and the exact tail is feasible.
    pub(super) flat_cap: Option<(Trajectory, f64)>,
    /// For a replan: the warm start c0. The objective is then ½‖c − c0‖² (the smallest
    /// change of the carried-over tail that meets the constraints), not the energy.
    pub(super) anchor: Option<Vec<f64>>,
    pub(super) samples: Vec<Node>,
    /// The dense verification's grid is 10× the larger of this and the number of samples
    /// (see [`super::verify::verify`]): 0 for a plan; a replan with fewer samples than its
    /// predecessor's density keeps that density's grid
    /// ([`PlannerSettings::replan_sample_fraction`]).
    pub(super) grid_samples: usize,
    /// Per sample, the two nodes of [`accel_stencil`] and the time between them: the
    /// actuators' accelerations by differences of their speeds (only with acceleration
    /// limits).
    pub(super) accel_nodes: Vec<([Node; 2], f64)>,
    pub(super) quad: Vec<Node>,
    pub(super) e_ref: f64,
    pub(super) p_ref: f64,
    /// The tuning ([`PlanOptions::settings`]).
    pub(super) settings: PlannerSettings,
    /// θ3 at the start and the end (rad): an end within the back-off of a bound of its range
    /// takes the back-off away near that end ([`Problem::theta3_backoff`]).
    pub(super) theta3_ends: (f64, f64),
    /// θ at the start and the end (rad), likewise for the Euler bound
    /// ([`Problem::theta_backoff`]).
    pub(super) theta_ends: (f64, f64),
}

/// Fraction of the fall over which a back-off returns beside an end that lies within it.
const BACKOFF_RAMP: f64 = 0.05;

/// The share in [0, 1] of a back-off kept at τ when the start (`near_start`) or the end
/// (`near_end`) lies within it: (τ/0.05)³ from such a start, ((1 − τ)/0.05)³ from such an
/// end, 1 elsewhere. A path leaves a bound from rest as τ², so the rows ask only what such a
/// path does, and the dense verification holds the true bound.
fn backoff_share(tau: f64, near_start: bool, near_end: bool) -> f64 {
    let mut w = 1.0f64;
    if near_start {
        w = w.min((tau / BACKOFF_RAMP).powi(3));
    }
    if near_end {
        w = w.min(((1.0 - tau) / BACKOFF_RAMP).powi(3));
    }
    w
}

pub(super) fn eval_basis(basis: &ChannelBasis, tau: f64, t: f64) -> ([f64; 3], Vec<[f64; 3]>) {
    let scale = |v: [f64; 3]| [v[0], v[1] / t, v[2] / (t * t)];
    let herm = scale(basis.hermite.eval(tau));
    let free = basis.free[..basis.n_free]
        .iter()
        .map(|p| scale(p.eval(tau)))
        .collect();
    (herm, free)
}

impl Problem {
    /// The back-off (rad) of θ3's lower and upper bound at τ: `settings.backoff` of the range,
    /// except beside an end whose θ3 lies within it (a lid released or landing closed, at the
    /// bound itself), where it grows from that end by [`backoff_share`].
    pub(super) fn theta3_backoff(&self, tau: f64) -> (f64, f64) {
        let (lo, hi) = self.limits.theta3;
        let band = self.settings.backoff * (hi - lo);
        let (a, b) = self.theta3_ends;
        (
            band * backoff_share(tau, a - lo < band, b - lo < band),
            band * backoff_share(tau, hi - a < band, hi - b < band),
        )
    }

    /// The back-off (rad) of the Euler bound |θ| ≤ 90° − `euler_margin` at τ:
    /// `settings.backoff` of the bound, except beside an end whose |θ| lies within it (an end
    /// the pre-check admits, on or just inside the bound), where it grows from that end by
    /// [`backoff_share`].
    pub(super) fn theta_backoff(&self, tau: f64) -> f64 {
        let bound = core::f64::consts::FRAC_PI_2 - self.limits.euler_margin;
        let band = self.settings.backoff * bound;
        let (a, b) = self.theta_ends;
        band * backoff_share(tau, bound - a.abs() < band, bound - b.abs() < band)
    }

    /// The |ḟ13| (or |D|/|A n|, see `regularity`) the trajectory must keep at τ (see
    /// `flat_end`, `flat_mid`).
    pub(super) fn flat_required(&self, tau: f64) -> f64 {
        let bump = 4.0 * tau * (1.0 - tau);
        let need = self.flat_end.max(self.flat_mid * bump * bump);
        match &self.flat_cap {
            None => need,
            Some((prev, t0)) => {
                let t = (t0 + tau * self.duration).min(prev.duration);
                let kept = match self.regularity {
                    Regularity::DSign => prev.motion(t).map(|p| p.margins.d),
                    _ => prev.f13_dot(t),
                };
                let had = kept.map_or(0.0, |d| (self.flat_sign * d).max(0.0));
                need.min(self.settings.cap_fraction * had / (1.0 + self.settings.flat_backoff))
                    .max(self.settings.cap_floor * need)
            }
        }
    }

    pub(super) fn node(&self, tau: f64, weight: f64) -> Node {
        let mut herm = [[0.0; 3]; 3];
        let mut free: [Vec<[f64; 3]>; 3] = Default::default();
        for ch in 0..3 {
            let (h, f) = eval_basis(&self.bases[ch], tau, self.duration);
            herm[ch] = h;
            free[ch] = f;
        }
        Node {
            tau,
            weight,
            herm,
            free,
            need: 0.0,
        }
    }

    /// Panels of the quadrature of ψ(tf) and the energy ([`Problem::set_quadrature`]).
    pub(super) fn quad_panels(&self) -> usize {
        self.quad.len() / gauss_legendre(0.0, 1.0).count()
    }

    /// The Gauss–Legendre nodes of ψ(tf) and the energy on `panels` equal panels of the fall.
    pub(super) fn set_quadrature(&mut self, panels: usize) {
        let mut quad = Vec::with_capacity(panels * 8);
        for k in 0..panels {
            let a = k as f64 / panels as f64;
            let b = (k + 1) as f64 / panels as f64;
            for (x, w) in gauss_legendre(a, b) {
                quad.push(self.node(x, w * self.duration));
            }
        }
        self.quad = quad;
    }

    pub(super) fn set_samples(&mut self, taus: &[f64]) {
        self.samples = taus
            .iter()
            .map(|&t| Node {
                need: self.flat_required(t),
                ..self.node(t, 0.0)
            })
            .collect();
        self.accel_nodes = if self.limits.accel.iter().any(Option::is_some) {
            taus.iter()
                .map(|&t| {
                    let (a, b) = accel_stencil(self.settings.accel_step, t);
                    (
                        [self.node(a, 0.0), self.node(b, 0.0)],
                        (b - a) * self.duration,
                    )
                })
                .collect()
        } else {
            Vec::new()
        };
    }

    /// Free coefficients that carry the part of `prev` from `t0` on over to this problem.
    ///
    /// The tail g(τ) of each channel, re-expressed on this problem's normalised time, is a
    /// member of the family built on g's own boundary data (the family holds every polynomial
    /// of degree ≤ 2r + n_free − 1 meeting its boundary data): its free coefficients are fitted
    /// (least squares on Chebyshev points, exact up to rounding when the degrees agree). With
    /// this problem's Hermite part the channel is then g plus the Hermite correction of the
    /// boundary mismatch (a measured start off the plan), which fades toward the end like
    /// (1 − τ)^r, so the slow end — where the ḟ13 margin is tight — is left as planned.
    /// `None` for another family or a non-finite fit.
    pub(super) fn fit_tail(&self, prev: &Trajectory, t0: f64) -> Option<Vec<f64>> {
        if prev.family != self.family || !(t0.is_finite() && prev.duration > 0.0) {
            return None;
        }
        let (a, b) = (t0 / prev.duration, self.duration / prev.duration);
        let mut c = vec![0.0; self.nc];
        for ch in 0..3 {
            let mut target = prev.channels[ch].affine(a, b);
            if self.family == Family::Sphere && ch == 1 {
                // The azimuth on this problem's branch: it starts at the principal α of the
                // measured start, the tail at α(t0), which may have wound.
                let shift = self.bases[1].hermite.eval(0.0)[0] - target.eval(0.0)[0];
                target.coeffs[0] +=
                    core::f64::consts::TAU * (shift / core::f64::consts::TAU).round();
            }
            let basis = &self.bases[ch];
            let nf = basis.n_free;
            let t = self.duration;
            let physical = |d: [f64; 3]| [d[0], d[1] / t, d[2] / (t * t)];
            let own = ChannelBasis::new(
                &Boundary {
                    start: physical(target.eval(0.0)),
                    end: physical(target.eval(1.0)),
                },
                basis.order,
                nf,
                t,
            );
            let taus = chebyshev_samples(4 * nf);
            let design =
                nalgebra::DMatrix::from_fn(taus.len(), nf, |i, j| own.free[j].eval(taus[i])[0]);
            let rhs = nalgebra::DVector::from_fn(taus.len(), |i, _| {
                target.eval(taus[i])[0] - own.hermite.eval(taus[i])[0]
            });
            let fit = design.svd(true, true).solve(&rhs, 1e-13).ok()?;
            let off = self.offsets[ch];
            c[off..off + nf].copy_from_slice(fit.as_slice());
        }
        c.iter().all(|x| x.is_finite()).then_some(c)
    }
}

/// Chebyshev points in (0, 1): they cluster toward the ends, where the boundary rates are
/// small and ḟ13 is closest to its margin.
pub(super) fn chebyshev_samples(n: usize) -> Vec<f64> {
    (0..n)
        .map(|j| 0.5 * (1.0 - (core::f64::consts::PI * (j as f64 + 0.5) / n as f64).cos()))
        .collect()
}

/// Boundary jets of χ and α for the Sphere family: from the posture angles, rates and
/// accelerations at the ends through [`crate::sphere::SpherePoint::inverse_jets`]; α ends `windings` turns
/// past the start's side of the end azimuth (0: the shorter way round).
pub(super) fn sphere_boundary(
    frame: &SphereFrame,
    m: &Maneuver,
    windings: i32,
) -> Result<(Boundary, Boundary), PlanError> {
    use core::f64::consts::{PI, TAU};
    for (end, q) in [("start", &m.start), ("end", &m.end)] {
        if !(-PI..=PI).contains(&q[2]) {
            return Err(PlanError::InvalidInput {
                what: "phi",
                message: format!(
                    "the sphere family takes phi in [-180, 180] deg at both ends; phi at the {end} is {:.4} deg",
                    q[2].to_degrees()
                ),
            });
        }
    }
    let jets = |q: &nalgebra::Vector4<f64>,
                r: &Vector3<f64>,
                a: &nalgebra::Vector2<f64>,
                turn: f64| {
        let (chi, alpha) = frame.chi_alpha(q[1], q[2]);
        let alpha = alpha + turn;
        frame
            .point(chi, alpha)
            .inverse_jets(chi, alpha, [q[1], r[0], a[0]], [q[2], r[1], a[1]])
            .ok_or_else(|| PlanError::InvalidInput {
                what: "sphere coordinates",
                message: "the posture lies on an axis of the sphere coordinates (D = ±|A n|) or at cos(theta) = 0".into(),
            })
    };
    let [c0, a0] = jets(&m.start, &m.start_rates, &m.start_accels, 0.0)?;
    let (_, alpha_f) = frame.chi_alpha(m.end[1], m.end[2]);
    let short = wrap_pi(alpha_f - a0[0]);
    let turn = a0[0] + short + TAU * f64::from(windings) - alpha_f;
    let [c1, a1] = jets(&m.end, &m.end_rates, &m.end_accels, turn)?;
    Ok((
        Boundary { start: c0, end: c1 },
        Boundary { start: a0, end: a1 },
    ))
}

/// The problem of a maneuver with `samples` constraint samples (Chebyshev points; usually
/// `opts.samples`) and, for a replan, the ḟ13 cap of its predecessor (see
/// [`Problem::flat_cap`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn build_problem(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    pre: &Precheck,
    peak_scale: [Option<f64>; 3],
    samples: usize,
    flat_cap: Option<(Trajectory, f64)>,
) -> Result<Problem, PlanError> {
    opts.validate()?;
    let t = m.duration;
    let nf = opts.degree + 1;
    let bnd = |a: [f64; 3], b: [f64; 3]| Boundary { start: a, end: b };
    let frame = SphereFrame::of(dev);
    // The Angles and Sphere families share the θ3 channel: value and rate fixed at both ends,
    // two more free functions for the same total degree.
    let t3 = bnd(
        [m.start[3], m.start_rates[2], 0.0],
        [m.end[3], m.end_rates[2], 0.0],
    );
    let with_t3 = |a: &Boundary, b: &Boundary| {
        let bases = [
            ChannelBasis::new(a, 3, nf, t),
            ChannelBasis::new(b, 3, nf, t),
            ChannelBasis::new(&t3, 2, nf + 2, t),
        ];
        (bases, [0, nf, 2 * nf], 3 * nf + 2)
    };
    let (bases, offsets, nc) = match opts.family {
        Family::Sphere => {
            let (chi, alpha) = sphere_boundary(&frame, m, opts.windings)?;
            with_t3(&chi, &alpha)
        }
        Family::Angles => {
            let th = bnd(
                [m.start[1], m.start_rates[0], m.start_accels[0]],
                [m.end[1], m.end_rates[0], m.end_accels[0]],
            );
            let ph = bnd(
                [m.start[2], m.start_rates[1], m.start_accels[1]],
                [m.end[2], m.end_rates[1], m.end_accels[1]],
            );
            with_t3(&th, &ph)
        }
        Family::FlatOutputs => {
            let (s, e) = (pre.flat.0, pre.flat.1);
            let ch = |k: usize| bnd([s.y[k], s.yd[k], s.ydd[k]], [e.y[k], e.yd[k], e.ydd[k]]);
            let bases = [
                ChannelBasis::new(&ch(0), 3, nf, t),
                ChannelBasis::new(&ch(1), 3, nf, t),
                ChannelBasis::new(&ch(2), 3, nf, t),
            ];
            (bases, [0, nf, 2 * nf], 3 * nf)
        }
    };
    let (flat_sign, flat_end, flat_mid) = match pre.regularity {
        // |D|/|A n| at least the margin's fraction of its smaller end value, all along.
        Regularity::DSign => {
            let need = limits.flat_margin * pre.d.0.abs().min(pre.d.1.abs());
            (pre.d.0.signum(), need, need)
        }
        // The end term is capped at the middle's: where the ends move D faster than its mean
        // rate, a margin of the end rates held all along would ask for more change of f13
        // than the maneuver has (∫|ḟ13| dt = |Δf13| along a monotone path).
        _ => {
            let mid = limits.flat_margin * pre.f13_change.abs() / t;
            let end = (limits.flat_margin * pre.f13_dot.0.abs().min(pre.f13_dot.1.abs())).min(mid);
            (pre.f13_change.signum(), end, mid)
        }
    };
    let mut problem = Problem {
        dev: *dev,
        frame,
        family: opts.family,
        duration: t,
        bases,
        offsets,
        nc,
        psi0: m.start[0],
        psi_target: m.end[0],
        limits: *limits,
        objective: opts.objective,
        peak_scale,
        regularity: pre.regularity,
        flat_sign,
        flat_end: flat_end.max(f64::MIN_POSITIVE),
        flat_mid,
        flat_cap,
        anchor: None,
        samples: Vec::new(),
        grid_samples: 0,
        accel_nodes: Vec::new(),
        quad: Vec::new(),
        e_ref: 1.0,
        p_ref: 1.0,
        settings: opts.settings,
        theta3_ends: (m.start[3], m.end[3]),
        theta_ends: (m.start[1], m.end[1]),
    };
    // A tumble turns ψ through several revolutions at rates far above an Angles path's: the
    // Sphere family integrates on the trajectory's own 128 panels.
    problem.set_quadrature(match opts.family {
        Family::Sphere => PSI_PANELS,
        _ => opts.settings.quad_panels,
    });
    problem.set_samples(&chebyshev_samples(samples));
    Ok(problem)
}

/// The problem of `m` under `limits` and `opts` with its pre-check `pre`, no peak scales, on
/// `opts.samples` samples and no replan cap: what the unit tests of the SCP start from.
#[cfg(test)]
pub(super) fn test_problem(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    pre: &Precheck,
) -> Problem {
    build_problem(dev, m, limits, opts, pre, [None; 3], opts.samples, None)
        .expect("the test's maneuver has a problem")
}

pub(in crate::planner) fn peak_scales(limits: &Limits, only: Option<usize>) -> [Option<f64>; 3] {
    let any_limit = limits.speed.iter().any(Option::is_some);
    let mut out = [None; 3];
    for i in 0..3 {
        out[i] = match only {
            Some(k) if k != i => None,
            _ if any_limit => limits.speed[i],
            _ => Some(1.0),
        };
        if only == Some(i) && out[i].is_none() {
            out[i] = Some(1.0);
        }
    }
    out
}

pub(super) fn trajectory(problem: &Problem, c: &[f64]) -> Result<Trajectory, PlanError> {
    let ch = |k: usize| -> Poly {
        let off = problem.offsets[k];
        problem.bases[k].compose(&c[off..off + problem.bases[k].n_free])
    };
    Ok(Trajectory::new(
        problem.dev,
        problem.family,
        problem.duration,
        [ch(0), ch(1), ch(2)],
        problem.psi0,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ḟ13 margin never asks for more change of f13 than the maneuver has: with Table I
    /// reversed's boundary rates 10⁴ times larger, the ends move f13 far faster than its
    /// mean rate, yet the required |ḟ13| integrates over the fall to at most flat_margin ×
    /// |Δf13| (∫|ḟ13| dt = |Δf13| on a monotone path, so more would be infeasible).
    #[test]
    fn the_f13_dot_margin_fits_the_change_of_f13() {
        let dev = Device::paper_laptop();
        let mut m = Maneuver::paper_reversed();
        m.start_rates *= 1e4;
        m.end_rates *= 1e4;
        let limits = Limits::default();
        let pre = crate::planner::check(&dev, &m, &limits)
            .expect("the signs are those of Table I reversed");
        let ends = pre.f13_dot.0.abs().min(pre.f13_dot.1.abs());
        assert!(ends * m.duration > 4.0 * pre.f13_change.abs(), "{ends}");
        let opts = PlanOptions::default();
        let problem = test_problem(&dev, &m, &limits, &opts, &pre);
        let asked: f64 = gauss_legendre(0.0, 1.0)
            .map(|(x, w)| w * problem.flat_required(x))
            .sum::<f64>()
            * m.duration;
        assert!(
            asked <= limits.flat_margin * pre.f13_change.abs() * (1.0 + 1e-12),
            "{asked} vs {}",
            pre.f13_change.abs()
        );
    }
}
