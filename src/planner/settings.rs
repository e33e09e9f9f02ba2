//! The planner's tuning: tolerances, trust-region and penalty parameters, back-offs, row
//! selection, quadrature and refinement counts, and the fallback strategy's knobs, in one
//! documented struct ([`PlannerSettings`], a field of [`super::PlanOptions`]).
//!
//! The defaults are the values the planner has been tuned and verified with (the stress sweep
//! of `examples/planner_stress.rs`, the tests of `tests/planner.rs`); each field says what it
//! does, its unit and why its default is what it is. Changing one changes the plans.

use super::PlanError;

/// Most Gauss–Legendre panels of [`PlannerSettings::quad_panels`].
pub const MAX_QUAD_PANELS: usize = 4096;
/// Most rows on each side of a θ3 extremum: [`PlannerSettings::cluster_half_width`] /
/// [`PlannerSettings::cluster_spacing`] (default 3).
pub const MAX_CLUSTER_ROWS_PER_SIDE: usize = 100;
/// Most rounds of [`PlannerSettings::refinements`].
pub const MAX_REFINEMENTS: usize = 100;
/// Most tries of [`PlannerSettings::sphere_windings`] (each one or two plans).
pub const MAX_SPHERE_WINDINGS: usize = 16;

/// Tuning of the sequential-convex-programming planner (see the module documentation).
///
/// "Normalised" constraint values are those of the QP's rows: θ3 over its range, speeds and
/// accelerations over their limits, the ḟ13 (or D) margin over its requirement, θ in rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerSettings {
    /// Violation of the normalised constraints at the samples below which an iterate is
    /// feasible. Default 1e-8: far below every back-off, so a converged plan meets its
    /// backed-off rows to rounding.
    pub feas_tol: f64,
    /// |ψ(tf) − ψf| (rad) below which an iterate lands on target. Default 1e-9 rad, five
    /// orders of magnitude inside the 0.01° (1.7e-4 rad) landing requirement.
    pub psi_tol: f64,
    /// |ψ(tf) − ψf| (rad) accepted from an iterate that stalls or reaches the iteration limit
    /// while feasible, and the landing a replan in flight stops at. Default 1e-5 rad
    /// (5.7e-4°), a twentieth of the 0.01° landing requirement.
    pub psi_accept: f64,
    /// |ψ(tf) − ψf| (rad) of a failed plan beyond which the turn itself is in question: the
    /// error says so and the geometric bound ([`super::psi_reach`]) is consulted before other
    /// families are tried. Default 1e-2 rad (0.57°), a thousand times
    /// [`PlannerSettings::psi_accept`].
    pub psi_off: f64,
    /// Largest difference (rad) between the plan's ψ(tf) and a second quadrature rule's that a
    /// plan may have. Default 1e-4 rad (0.0057°); Table I reversed differs by below 1e-9 rad.
    pub psi_quadrature_tol: f64,
    /// Back-off of the θ3, speed and acceleration bounds and of the Euler bound on |θ| at the
    /// samples, as a fraction of the range or limit, so that the trajectory between the
    /// samples stays inside the true bounds checked by the dense verification (θ3's is taken
    /// away beside an end that lies within it). Default 1e-3 (0.1 %).
    pub backoff: f64,
    /// The same for the ḟ13 (or D) margin, as a fraction of the required value.
    /// Default 0.1 (10 %).
    pub flat_backoff: f64,
    /// A replan's ḟ13 requirement is capped at this fraction of what its predecessor has at
    /// the same time (net of the back-off), so that the exact tail stays feasible.
    /// Default 0.9.
    pub cap_fraction: f64,
    /// The cap never goes below this fraction of the usual requirement. Default 1e-3: the
    /// margin rows are divided by the requirement, which must stay positive.
    pub cap_floor: f64,
    /// Relative predicted merit reduction below which an iterate is stationary.
    /// Default 1e-8.
    pub opt_tol: f64,
    /// A feasible iterate whose accepted steps gained less than this (relative merit) for
    /// [`PlannerSettings::stall_iterations`] steps in a row is final. Default 1e-6.
    pub stall_tol: f64,
    /// See [`PlannerSettings::stall_tol`]. Default 5 steps.
    pub stall_iterations: usize,
    /// Steps in a row without progress, feasible with ψ within
    /// [`PlannerSettings::psi_accept`], after which the iterate is final (reported as
    /// reaching the iteration limit). Default 20 steps.
    pub loose_stall_iterations: usize,
    /// First trust region (max norm on the free coefficients) of a cold plan. Default 1.0:
    /// from the Hermite start the first steps reach the edge of any smaller one; with 0.5
    /// Table I reversed took 12 QPs (206 Clarabel iterations), with 1.0 it takes 9 (164); on
    /// the stress sweep the two plan the same maneuvers with about the same work (91.9 and
    /// 93.7 QPs per plan), 2.0 and 4.0 no better.
    pub rho0: f64,
    /// First trust region of a replan. Default 0.05: its warm start is close to the answer.
    pub replan_rho0: f64,
    /// Largest trust region (it doubles after a good step that reached its edge).
    /// Default 8.0, eight times [`PlannerSettings::rho0`].
    pub rho_max: f64,
    /// Trust region below which a run has collapsed. Default 1e-12, rounding on
    /// coefficients of order one.
    pub rho_min: f64,
    /// Fewest constraint samples of a replan. A replan keeps its predecessor's density of
    /// samples in time (`samples` × remaining / previous duration); default 24, so that a
    /// short remaining fall is still sampled at more than a handful of points.
    pub min_replan_samples: usize,
    /// Fraction of those samples that a replan solves on; its dense verification keeps the
    /// grid of the full count (10× it), so a replan is checked as densely as before and a
    /// point the fewer samples miss joins them as in any refinement. Default 0.5: the replan
    /// at t = 0.2 s of Table I reversed (bench `replan_t0.2_measured_off_plan`) solves on 38
    /// samples instead of 75 with the same steps, and the landing studies (200 runs each of
    /// the replanning and adaptive loops, Table I and from rest) land as often as with all.
    pub replan_sample_fraction: f64,
    /// Violation of the backed-off constraints at the samples that a replan accepts, as a
    /// fraction of [`PlannerSettings::backoff`]. Default 0.5 (half the back-off: the true
    /// bounds hold there).
    pub replan_feas_fraction: f64,
    /// A replan's iterate that meets the constraints with |ψ(tf) − ψf| at most this (rad)
    /// first tries a ψ projection (one Gauss–Newton step on ψ alone) before another QP.
    /// Default 1e-2 rad: within that the projection's quadratic convergence usually lands it.
    pub project_psi: f64,
    /// Clarabel's tolerance for a step is this fraction of the relative merit reduction the
    /// last step predicted, within [`PlannerSettings::qp_tol_min`],
    /// [`PlannerSettings::qp_tol_max`], and tightened tenfold after a rejected step. The SCP
    /// evaluates feasibility and ψ(tf) of every iterate exactly, so a loose QP far from the
    /// solution costs at most a step; near it, the predicted reduction must be resolved for
    /// the trust-region ratio and the stationarity test. Default 1e-2.
    pub qp_tol_fraction: f64,
    /// Loosest QP tolerance (the first step's). Default 1e-5.
    pub qp_tol_max: f64,
    /// Tightest QP tolerance. Default 1e-7.
    pub qp_tol_min: f64,
    /// Loosest QP tolerance of a replan (its first step's), in place of
    /// [`PlannerSettings::qp_tol_max`]. A replan stops at the first iterate whose exact
    /// evaluation meets the constraints, so a step need not be resolved further than what
    /// the trust-region ratio needs. Default 1e-3: that replan's QP takes 8 Clarabel
    /// iterations instead of 11 at 1e-5, with the same steps (1e-2 saves two more, 4 % of
    /// its time).
    pub replan_qp_tol: f64,
    /// First exact-penalty weight on the constraint slacks. Default 100: large against the
    /// objective, which is normalised to 1 at a plan's start, so that from the first QP a
    /// slack costs more than the objective can gain.
    pub mu0: f64,
    /// Penalty weight beyond which a stationary infeasible iterate is final (raised tenfold
    /// each time). Default 1e10.
    pub mu_max: f64,
    /// Weight of the normalised energy beside the normalised peak in the peak objective: a
    /// small term that chooses among paths of the same peak. Default 1e-3.
    pub peak_energy_weight: f64,
    /// Rows within this normalised distance of being active enter the first QP of a step.
    /// Default 0.05.
    pub active_band: f64,
    /// Rows whose dual exceeds this in a QP enter the first QP of the next step too.
    /// Default 1e-6.
    pub active_dual: f64,
    /// Rounds of refinement (points the dense verification finds violated added to the
    /// samples, then the SCP resumed) before a plan is refused. Default 6.
    pub refinements: usize,
    /// Gauss–Legendre panels (8 nodes each) for ψ(tf) and the energy inside the SCP of the
    /// Angles and flat-output families (the Sphere family uses the trajectory's own
    /// panels); the plan's ψ uses the finer rule of its trajectory, and the two are
    /// compared ([`PlannerSettings::psi_quadrature_tol`]). Default 16.
    pub quad_panels: usize,
    /// Half-width (in τ, a fraction of the fall) of the central differences that give the
    /// actuators' accelerations from their exact speeds. Default 1e-4: on polynomial channels
    /// the difference's error is ~1e-8 of the acceleration, far inside the back-off.
    pub accel_step: f64,
    /// Half-width (in τ) of the cluster of θ3 rows placed around each extremum of θ3.
    /// Default 0.0075: a step moves a peak by up to about this much.
    pub cluster_half_width: f64,
    /// Spacing (in τ) of the rows of such a cluster. Default 0.0025: close enough that the
    /// overshoot of a peak between two rows stays below the back-off.
    pub cluster_spacing: f64,
    /// When the ḟ13 margin stops a plan, the planner tries the margin divided by this (once).
    /// Default 5 (a fifth).
    pub flat_margin_relax: f64,
    /// The D margin a plan that keeps D of one sign ([`crate::planner::Regularity::DSign`]:
    /// every plan from rest) tries first, as a fraction of the smaller |D|/|A n| of its ends:
    /// where the planner finds no plan with it, it plans with `Limits::flat_margin`, the
    /// requirement (a plan's `limits` say which it kept; replans keep the plan's). Near
    /// D = 0 the rotor speeds grow as 1/D, and a closed loop on a model a few percent off
    /// lands fewer drops whose path comes close to it: on 30 random devices and drops from
    /// rest (README, "Devices of any layout"), paths that kept |D|/|A n| ≥ 0.05 landed 99.4 %
    /// of realistic runs and those within 0.01 about 8 in 10; with 0.75, 2876 of 3000 runs
    /// landed against 2843 with the requirement alone (0.25). Default 0.75; at most
    /// `Limits::flat_margin` turns it off.
    pub d_keep: f64,
    /// Windings of the Sphere family's tries beyond the shorter way round: the first this
    /// many non-zero windings with which a tumble can land. Default 2.
    pub sphere_windings: usize,
    /// Regularisation of the coefficients in the LP that finds the Sphere family's χ rate
    /// floor (it bounds the solution set). Default 1e-9.
    pub rate_floor_reg: f64,
    /// Print each QP (size, Clarabel iterations, time, status), each SCP iteration (merit,
    /// objective, violation, ψ error, ratio, trust region, penalty) and each point the dense
    /// verification rejects to standard error. Default off.
    pub trace: bool,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            feas_tol: 1e-8,
            psi_tol: 1e-9,
            psi_accept: 1e-5,
            psi_off: 1e-2,
            psi_quadrature_tol: 1e-4,
            backoff: 1e-3,
            flat_backoff: 1e-1,
            cap_fraction: 0.9,
            cap_floor: 1e-3,
            opt_tol: 1e-8,
            stall_tol: 1e-6,
            stall_iterations: 5,
            loose_stall_iterations: 20,
            rho0: 1.0,
            replan_rho0: 0.05,
            rho_max: 8.0,
            rho_min: 1e-12,
            min_replan_samples: 24,
            replan_sample_fraction: 0.5,
            replan_feas_fraction: 0.5,
            project_psi: 1e-2,
            qp_tol_fraction: 1e-2,
            qp_tol_max: 1e-5,
            qp_tol_min: 1e-7,
            replan_qp_tol: 1e-3,
            mu0: 100.0,
            mu_max: 1e10,
            peak_energy_weight: 1e-3,
            active_band: 0.05,
            active_dual: 1e-6,
            refinements: 6,
            quad_panels: 16,
            accel_step: 1e-4,
            cluster_half_width: 0.0075,
            cluster_spacing: 0.0025,
            flat_margin_relax: 5.0,
            d_keep: 0.75,
            sphere_windings: 2,
            rate_floor_reg: 1e-9,
            trace: false,
        }
    }
}

impl PlannerSettings {
    /// A coarser stall test for surveys of many maneuvers (an atlas, rotor sizing): a
    /// feasible iterate is final once 5 accepted steps in a row gained less than 1e-3 of the
    /// merit each, and one whose ψ creeps within [`PlannerSettings::psi_accept`] after 5
    /// such steps. Plans are verified as always but stop short of the energy optimum: on 200
    /// releases from rest of the paper laptop every cell planned or was refused as with the
    /// defaults, about 2.7 times faster (41 QPs per planned cell against 94), with the energy
    /// +0.04 % at the median, +5.2 % at p90 and +30 % at worst.
    pub fn survey() -> Self {
        PlannerSettings {
            stall_tol: 1e-3,
            loose_stall_iterations: 5,
            ..PlannerSettings::default()
        }
    }

    /// Violation of the backed-off constraints that a replan accepts:
    /// [`PlannerSettings::replan_feas_fraction`] × [`PlannerSettings::backoff`].
    pub fn replan_feas_tol(&self) -> f64 {
        self.replan_feas_fraction * self.backoff
    }

    /// The rate floor that the Sphere family's degree selection asks of a degree, as a
    /// multiple of `Limits::flat_margin`: the margin plus the samples' back-off.
    pub fn rate_floor_factor(&self) -> f64 {
        1.0 + self.flat_backoff
    }

    /// Check that every tolerance, weight and step is finite and positive, that fractions
    /// are below 1 where they must be, that the ranges are ordered and that the counts that
    /// bound a loop lie in their ranges (at least 1 where a loop needs a pass, and at most
    /// what a plan can use).
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |what: &'static str, rule: &str, value: String| {
            Err(PlanError::InvalidInput {
                what,
                message: format!("settings.{what} must be {rule}, got {value}"),
            })
        };
        let positive = [
            ("feas_tol", self.feas_tol),
            ("psi_tol", self.psi_tol),
            ("psi_accept", self.psi_accept),
            ("psi_off", self.psi_off),
            ("psi_quadrature_tol", self.psi_quadrature_tol),
            ("flat_backoff", self.flat_backoff),
            ("opt_tol", self.opt_tol),
            ("stall_tol", self.stall_tol),
            ("rho0", self.rho0),
            ("replan_rho0", self.replan_rho0),
            ("rho_max", self.rho_max),
            ("rho_min", self.rho_min),
            ("project_psi", self.project_psi),
            ("qp_tol_fraction", self.qp_tol_fraction),
            ("qp_tol_max", self.qp_tol_max),
            ("replan_qp_tol", self.replan_qp_tol),
            ("qp_tol_min", self.qp_tol_min),
            ("mu0", self.mu0),
            ("mu_max", self.mu_max),
            ("peak_energy_weight", self.peak_energy_weight),
            ("active_band", self.active_band),
            ("active_dual", self.active_dual),
            ("cluster_half_width", self.cluster_half_width),
            ("cluster_spacing", self.cluster_spacing),
            ("rate_floor_reg", self.rate_floor_reg),
        ];
        for (what, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(what, "finite and positive", format!("{v}"));
            }
        }
        let fractions = [
            ("backoff", self.backoff),
            ("cap_fraction", self.cap_fraction),
            ("cap_floor", self.cap_floor),
            ("replan_feas_fraction", self.replan_feas_fraction),
        ];
        for (what, v) in fractions {
            if !(v > 0.0 && v < 1.0) {
                return bad(what, "in (0, 1)", format!("{v}"));
            }
        }
        if !(self.replan_sample_fraction > 0.0 && self.replan_sample_fraction <= 1.0) {
            return bad(
                "replan_sample_fraction",
                "in (0, 1]",
                format!("{}", self.replan_sample_fraction),
            );
        }
        if !(self.accel_step > 0.0 && self.accel_step < 0.5) {
            return bad("accel_step", "in (0, 0.5)", format!("{}", self.accel_step));
        }
        if !(self.flat_margin_relax.is_finite() && self.flat_margin_relax > 1.0) {
            return bad(
                "flat_margin_relax",
                "finite and above 1",
                format!("{}", self.flat_margin_relax),
            );
        }
        if !(self.d_keep >= 0.0 && self.d_keep < 1.0) {
            return bad("d_keep", "in [0, 1)", format!("{}", self.d_keep));
        }
        for (what, lo, bound, hi) in [
            (
                "qp_tol_min",
                self.qp_tol_min,
                "the smaller of settings.qp_tol_max and settings.replan_qp_tol",
                self.qp_tol_max.min(self.replan_qp_tol),
            ),
            (
                "rho_min",
                self.rho_min,
                "the smaller of settings.rho0 and settings.replan_rho0",
                self.rho0.min(self.replan_rho0),
            ),
            ("rho0", self.rho0, "settings.rho_max", self.rho_max),
            (
                "replan_rho0",
                self.replan_rho0,
                "settings.rho_max",
                self.rho_max,
            ),
            ("mu0", self.mu0, "settings.mu_max", self.mu_max),
        ] {
            if lo > hi {
                return bad(what, &format!("at most {bound} ({hi})"), format!("{lo}"));
            }
        }
        // A θ3 extremum gets 2 k + 1 rows, k = cluster_half_width / cluster_spacing.
        let per_side = self.cluster_half_width / self.cluster_spacing;
        if per_side > MAX_CLUSTER_ROWS_PER_SIDE as f64 {
            return bad(
                "cluster_spacing",
                &format!(
                    "at least settings.cluster_half_width / {MAX_CLUSTER_ROWS_PER_SIDE} ({}), so \
                     that a theta3 extremum gets at most {} rows",
                    self.cluster_half_width / MAX_CLUSTER_ROWS_PER_SIDE as f64,
                    2 * MAX_CLUSTER_ROWS_PER_SIDE + 1
                ),
                format!("{}", self.cluster_spacing),
            );
        }
        // The counts bound loops and allocations: at least 1 where a loop needs a pass,
        // and at most what a plan can use (a huge count would only hang or exhaust memory).
        let iterations = *super::MAX_ITERATIONS_RANGE.end();
        let samples = *super::SAMPLES_RANGE.end();
        for (what, v, lo, hi) in [
            ("stall_iterations", self.stall_iterations, 1, iterations),
            (
                "loose_stall_iterations",
                self.loose_stall_iterations,
                1,
                iterations,
            ),
            ("min_replan_samples", self.min_replan_samples, 1, samples),
            ("quad_panels", self.quad_panels, 1, MAX_QUAD_PANELS),
            ("refinements", self.refinements, 0, MAX_REFINEMENTS),
            (
                "sphere_windings",
                self.sphere_windings,
                0,
                MAX_SPHERE_WINDINGS,
            ),
        ] {
            if !(lo..=hi).contains(&v) {
                return bad(what, &format!("in {lo}..={hi}"), format!("{v}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults pass; each kind of bad value is refused naming the field and the value.
    #[test]
    fn settings_are_checked_field_by_field() {
        assert_eq!(PlannerSettings::default().validate(), Ok(()));
        assert_eq!(PlannerSettings::survey().validate(), Ok(()));
        let cases = [
            (
                PlannerSettings {
                    backoff: 0.0,
                    ..PlannerSettings::default()
                },
                "backoff",
                "in (0, 1), got 0",
            ),
            (
                PlannerSettings {
                    feas_tol: f64::NAN,
                    ..PlannerSettings::default()
                },
                "feas_tol",
                "finite and positive, got NaN",
            ),
            (
                PlannerSettings {
                    qp_tol_min: 1e-3,
                    ..PlannerSettings::default()
                },
                "qp_tol_min",
                "at most the smaller of settings.qp_tol_max and settings.replan_qp_tol (0.00001), got 0.001",
            ),
            (
                PlannerSettings {
                    quad_panels: 0,
                    ..PlannerSettings::default()
                },
                "quad_panels",
                "in 1..=4096, got 0",
            ),
            (
                PlannerSettings {
                    refinements: 1 << 40,
                    ..PlannerSettings::default()
                },
                "refinements",
                "in 0..=100, got 1099511627776",
            ),
            (
                PlannerSettings {
                    replan_sample_fraction: 1.5,
                    ..PlannerSettings::default()
                },
                "replan_sample_fraction",
                "in (0, 1], got 1.5",
            ),
            (
                PlannerSettings {
                    replan_qp_tol: 1e-8,
                    ..PlannerSettings::default()
                },
                "qp_tol_min",
                "settings.replan_qp_tol (0.00000001), got 0.0000001",
            ),
            (
                PlannerSettings {
                    flat_margin_relax: 1.0,
                    ..PlannerSettings::default()
                },
                "flat_margin_relax",
                "finite and above 1, got 1",
            ),
            (
                PlannerSettings {
                    d_keep: 1.0,
                    ..PlannerSettings::default()
                },
                "d_keep",
                "in [0, 1), got 1",
            ),
            (
                PlannerSettings {
                    d_keep: f64::NAN,
                    ..PlannerSettings::default()
                },
                "d_keep",
                "in [0, 1), got NaN",
            ),
        ];
        for (settings, what, tail) in cases {
            match settings.validate() {
                Err(e @ PlanError::InvalidInput { .. }) => {
                    assert_eq!(e.condition(), what);
                    let msg = e.to_string();
                    assert!(
                        msg.starts_with(&format!("settings.{what} must be "))
                            && msg.ends_with(tail),
                        "{msg}"
                    );
                }
                other => panic!("{what}: expected InvalidInput, got {other:?}"),
            }
        }
    }

    /// The settings reach the planner through [`crate::planner::PlanOptions`]: tracing
    /// changes nothing of the plan (the same coefficients to the bit and the same solver
    /// work), a first trust region of 0.5 instead of 1 costs Table I reversed more QPs (12
    /// against 9, the figures `rho0` cites), and a bad setting is refused before planning.
    #[test]
    fn the_settings_reach_the_planner() {
        use crate::device::Device;
        use crate::planner::{plan, Limits, Maneuver, PlanOptions};
        let (dev, m) = (Device::paper_laptop(), Maneuver::paper_reversed());
        let with = |settings: PlannerSettings| {
            let opts = PlanOptions {
                settings,
                ..PlanOptions::default()
            };
            plan(&dev, &m, &Limits::default(), &opts)
        };
        let base = with(PlannerSettings::default()).expect("Table I reversed plans");
        let traced = with(PlannerSettings {
            trace: true,
            ..PlannerSettings::default()
        })
        .expect("Table I reversed plans when traced");
        assert_eq!(traced.coefficients, base.coefficients);
        assert_eq!(
            (traced.report.qp_solves, traced.report.qp_iterations),
            (base.report.qp_solves, base.report.qp_iterations)
        );
        let small = with(PlannerSettings {
            rho0: 0.5,
            ..PlannerSettings::default()
        })
        .expect("Table I reversed plans from a smaller trust region");
        assert!(
            small.report.qp_solves > base.report.qp_solves,
            "{} vs {}",
            small.report.qp_solves,
            base.report.qp_solves
        );
        match with(PlannerSettings {
            psi_tol: -1.0,
            ..PlannerSettings::default()
        }) {
            Err(e @ PlanError::InvalidInput { .. }) => assert_eq!(e.condition(), "psi_tol"),
            other => panic!("expected InvalidInput, got {other:?}"),
        }
    }

    /// A replan solves on `replan_sample_fraction` of its predecessor's density of samples
    /// and verifies on the grid of the full density (10× it, plus both ends and the extrema
    /// between grid points), whatever the fraction: at t = 0.2 s of Table I reversed (0.8 s,
    /// 100 samples) from a state 0.5° off the plan, 38 samples at the default half and 75 at
    /// 1, both on 752 grid points or more (the options record the 75 for the next replan),
    /// both verified feasible and within the limits.
    #[test]
    fn a_replan_keeps_its_grid_with_fewer_samples() {
        use crate::device::Device;
        use crate::planner::{plan, replan, Limits, Maneuver, PlanOptions};
        let (dev, m, lim) = (
            Device::paper_laptop(),
            Maneuver::paper_reversed(),
            Limits::default(),
        );
        let p = plan(&dev, &m, &lim, &PlanOptions::default()).expect("Table I reversed plans");
        let t = 0.2;
        let here = p.eval(t).unwrap();
        let off = nalgebra::Vector4::new(0.5, -0.5, 0.5, 0.25).map(f64::to_radians);
        let tail = Maneuver {
            duration: m.duration - t,
            start: here.posture + off,
            start_rates: here.rates,
            start_accels: here.accels,
            ..m
        };
        for (fraction, samples) in [(0.5, 38), (1.0, 75)] {
            let opts = PlanOptions {
                settings: PlannerSettings {
                    replan_sample_fraction: fraction,
                    ..PlannerSettings::default()
                },
                ..PlanOptions::default()
            };
            let r = replan(&dev, &tail, &lim, &opts, &p.trajectory, t).expect("the replan plans");
            let rep = &r.report;
            assert_eq!(rep.samples, samples, "fraction {fraction}");
            assert!(rep.verified_points >= 752, "{}", rep.verified_points);
            assert_eq!(rep.status, crate::planner::PlanStatus::Feasible);
            assert_eq!(r.options.samples, 75, "the options keep the density count");
            assert!(
                rep.margin_theta3.0 >= 0.0 && rep.margin_theta3.1 >= 0.0 && rep.margin_flat >= 0.0,
                "{rep:?}"
            );
            assert!(
                rep.end_error[0].abs() <= opts.settings.psi_accept,
                "{rep:?}"
            );
        }
    }

    /// The derived figures follow their fields: half the back-off for a replan's
    /// feasibility, the margin plus its back-off for the rate floor.
    #[test]
    fn derived_figures_follow_their_fields() {
        let s = PlannerSettings::default();
        assert_eq!(s.replan_feas_tol(), 5e-4);
        assert_eq!(s.rate_floor_factor(), 1.1);
        let t = PlannerSettings {
            backoff: 1e-2,
            flat_backoff: 0.5,
            ..s
        };
        assert_eq!(t.replan_feas_tol(), 5e-3);
        assert_eq!(t.rate_floor_factor(), 1.5);
    }
}
