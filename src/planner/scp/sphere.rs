//! The Sphere family's choices: the lowest degree of p_k2 whose χ polynomial can brake from
//! the boundary rates of D while keeping it monotone (an LP for the best rate floor a degree
//! allows), and the (degree, windings) tries of a plan whose θ, φ paths missed ψf.

use clarabel::solver::SolverStatus;

use super::transcribe::{chebyshev_samples, sphere_boundary};
use crate::planner::qp::Qp;
use crate::planner::{Limits, Maneuver, PlanOptions};
use crate::sphere::SphereFrame;
use crate::trajectory::{Boundary, ChannelBasis};

/// (degree of p_k2, windings) of the Sphere family that a plan whose θ, φ paths missed ψf
/// tries, in order, from the lowest degree that brakes D (`degree`): the shorter way round;
/// each of the first `extra` (`settings.sphere_windings`) non-zero `windings` at that degree
/// and four degrees higher (a tumble's polynomials must follow several turns of α); the
/// shorter way with p_k2 two and four degrees higher. Degrees are capped at the largest
/// allowed; repeats dropped.
pub(in crate::planner) fn sphere_tries(
    degree: usize,
    windings: &[i32],
    extra: usize,
) -> Vec<(usize, i32)> {
    let top = *crate::planner::DEGREE_RANGE.end();
    let mut tries = vec![(degree, 0)];
    for &w in windings.iter().filter(|w| **w != 0).take(extra) {
        tries.push((degree, w));
        tries.push(((degree + 4).min(top), w));
    }
    tries.push(((degree + 2).min(top), 0));
    tries.push(((degree + 4).min(top), 0));
    let mut seen = Vec::with_capacity(tries.len());
    tries.retain(|t| {
        let new = !seen.contains(t);
        seen.push(*t);
        new
    });
    tries
}

/// The boundary rates of χ over its mean rate Δχ/T, at the start and the end.
pub(super) fn chi_rate_ratios(chi: &Boundary, duration: f64) -> (f64, f64) {
    let mean = (chi.end[0] - chi.start[0]) / duration;
    (chi.start[1] / mean, chi.end[1] / mean)
}

/// The smaller of the boundary rates of χ over its mean rate Δχ/T, at most 1: the end term
/// of the ḟ13 margin in units of the middle's (see `Problem::flat_end`).
pub(super) fn rate_weight_at_ends(chi: &Boundary, duration: f64) -> f64 {
    let (start, end) = chi_rate_ratios(chi, duration);
    start.min(end).clamp(1e-9, 1.0)
}

/// The shape of the ḟ13 margin along the fall (`Problem::flat_required`) in units of its
/// middle value, with end weight `ends`.
pub(super) fn rate_weight(ends: f64, tau: f64) -> f64 {
    let bump = 4.0 * tau * (1.0 - tau);
    ends.max(bump * bump)
}

/// A Sphere-family χ channel must keep D monotone (χ̇ of one sign, docs/theory.md §4) while it
/// brakes from the maneuver's boundary rates of χ, which can be many times its mean rate
/// Δχ/T: polynomials brake only so fast. The largest s such that some χ channel with
/// `n_free` free coefficients has sign(Δχ) χ̇ ≥ s w(τ) |Δχ|/T at the samples `taus`, w the
/// shape of the ḟ13 margin ([`rate_weight`]; ḟ13 = c Ḋ/D² ∝ χ̇ to first order in the change
/// of D), by an LP in Clarabel; s ≤ 1. s ≤ 0 says that no member keeps χ monotone at all.
/// `None` when the LP fails or Δχ = 0.
pub(super) fn chi_rate_floor(
    chi: &Boundary,
    n_free: usize,
    duration: f64,
    taus: &[f64],
    reg: f64,
) -> Option<f64> {
    let basis = ChannelBasis::new(chi, 3, n_free, duration);
    let change = chi.end[0] - chi.start[0];
    if change == 0.0 || !change.is_finite() {
        return None;
    }
    let (sign, scale) = (change.signum(), 1.0 / change.abs());
    let ends = rate_weight_at_ends(chi, duration);
    // Variables: the free coefficients over |Δχ|, then s. In τ the mean rate is Δχ.
    let n = n_free + 1;
    let mut qp = Qp::new(n);
    for k in 0..n_free {
        qp.p[k * n + k] = reg;
    }
    qp.q[n_free] = -1.0;
    let mut row = vec![0.0; n];
    for &tau in taus {
        for (k, f) in basis.free[..n_free].iter().enumerate() {
            row[k] = -sign * f.eval(tau)[1];
        }
        row[n_free] = rate_weight(ends, tau);
        qp.push_row(&row, sign * basis.hermite.eval(tau)[1] * scale);
    }
    row.fill(0.0);
    row[n_free] = 1.0;
    qp.push_row(&row, 1.0);
    let sol = qp.solve(1e-9);
    matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    )
    .then(|| sol.x[n_free])
    .filter(|s| s.is_finite())
}

/// The smallest degree of p_k2, from `opts.degree` up to the largest allowed, whose Sphere
/// χ channel can keep the ḟ13 margin with its back-off by [`chi_rate_floor`], else the
/// largest if it can keep χ monotone at all (and `opts.degree` when the floor is not
/// known); `Err` with the floor at the largest degree (≤ 0) and the boundary rates of χ
/// over its mean ([`chi_rate_ratios`]) when no χ polynomial of the family keeps D monotone.
pub(in crate::planner) fn sphere_degree(
    frame: &SphereFrame,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
) -> Result<usize, (f64, (f64, f64))> {
    // Ends the family cannot take fail its tries with their own error.
    let Ok((chi, _)) = sphere_boundary(frame, m, 0) else {
        return Ok(opts.degree);
    };
    let taus = chebyshev_samples(opts.samples);
    let top = *crate::planner::DEGREE_RANGE.end();
    let mut best = f64::NAN;
    for degree in opts.degree..=top {
        let floor = chi_rate_floor(
            &chi,
            degree + 1,
            m.duration,
            &taus,
            opts.settings.rate_floor_reg,
        )
        .unwrap_or(f64::NAN);
        if floor >= opts.settings.rate_floor_factor() * limits.flat_margin {
            return Ok(degree);
        }
        best = floor;
    }
    // Only a floor the LP found ≤ 0 rules the family out.
    if best <= 0.0 {
        Err((best, chi_rate_ratios(&chi, m.duration)))
    } else if best.is_nan() {
        Ok(opts.degree)
    } else {
        Ok(top)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::PlannerSettings;

    /// χ boundary data over 1 s with Δχ = 0.01 and end rates `ratio` times the mean.
    fn braking(ratio: (f64, f64)) -> Boundary {
        Boundary {
            start: [1.4, 0.01 * ratio.0, 0.0],
            end: [1.41, 0.01 * ratio.1, 0.0],
        }
    }

    /// The LP's floor against an independent route: the smallest rate at the samples over
    /// the margin's shape (end weight the smaller end ratio, at most 1, then (4τ(1 − τ))²) is
    /// a concave function of the free coefficients, and a subgradient ascent on it from the
    /// Hermite part approaches the floor from below without passing it. With end
    /// rates at the mean the straight line is a member and the floor is 1; more free
    /// coefficients never lower it; end rates 12 times the mean cannot be braked without
    /// turning back at degree 4, while 3 and 2 times can.
    #[test]
    fn the_chi_rate_floor_is_the_best_the_family_does() {
        let taus = chebyshev_samples(100);
        let at = |c: &Boundary, n: usize| {
            chi_rate_floor(c, n, 1.0, &taus, PlannerSettings::default().rate_floor_reg).unwrap()
        };
        assert!((at(&braking((1.0, 1.0)), 5) - 1.0).abs() < 1e-6);
        for ratio in [(3.0, 2.0), (12.0, 12.0), (24.3, 2.2), (0.1, 0.4)] {
            let c = braking(ratio);
            let mut last = f64::NEG_INFINITY;
            for n in [5, 8, 11] {
                let floor = at(&c, n);
                assert!(floor >= last - 1e-7, "{ratio:?} n {n}: {floor} < {last}");
                last = floor;
                let basis = ChannelBasis::new(&c, 3, n, 1.0);
                let mut coeffs = vec![0.0; n];
                let mut best = f64::NEG_INFINITY;
                for k in 0..20_000 {
                    let poly = basis.compose(&coeffs);
                    let ends = ratio.0.min(ratio.1).min(1.0);
                    let (worst, tau) = taus
                        .iter()
                        .map(|t| {
                            let bump = 4.0 * t * (1.0 - t);
                            (poly.eval(*t)[1] / 0.01 / ends.max(bump * bump), *t)
                        })
                        .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
                    best = best.max(worst);
                    let step = 2e-3 / (1.0 + k as f64).sqrt();
                    for (x, f) in coeffs.iter_mut().zip(&basis.free[..n]) {
                        *x += step * f.eval(tau)[1] / rate_weight(ends, tau);
                    }
                }
                // (The LP caps the floor at 1.)
                let capped = floor >= 1.0 - 1e-9;
                assert!(
                    best <= floor + 1e-7 || capped,
                    "{ratio:?} n {n}: {best} > {floor}"
                );
                // The ascent is slow on the richer bases; on the smallest it gets close.
                if n == 5 {
                    assert!(
                        best >= floor - 0.05 * floor.abs().max(1.0),
                        "{ratio:?} n {n}: {best} vs {floor}"
                    );
                }
            }
        }
        assert!(at(&braking((12.0, 12.0)), 5) < 0.0);
        assert!(at(&braking((3.0, 2.0)), 5) > 0.3);
    }

    /// The tries start at the braking degree, wind the two fewest non-zero windings at it
    /// and four degrees higher, then go richer the shorter way; capped at degree 10, no repeats.
    #[test]
    fn the_sphere_tries_follow_the_windings() {
        assert_eq!(
            sphere_tries(4, &[0, 1, -2, 3], 2),
            vec![(4, 0), (4, 1), (8, 1), (4, -2), (8, -2), (6, 0), (8, 0)]
        );
        assert_eq!(sphere_tries(9, &[], 2), vec![(9, 0), (10, 0)]);
    }
}
