//! The convex subproblem of one SCP step: the QP in the coefficient step (Gauss–Newton or
//! anchored objective, trust region, ℓ∞ slacks with an exact penalty, the ψ(tf) rows and the
//! peak epigraph), assembled by constraint generation (rows near activity first, then every
//! omitted row the step violates) and solved by Clarabel.

use clarabel::solver::SolverStatus;

use super::linearize::Lin;
use super::transcribe::Problem;
use crate::planner::qp::Qp;
use crate::planner::Objective;

impl Problem {
    /// Build and solve the QP for a step from `lin`. The quadratic term is the Gauss–Newton
    /// energy Hessian plus λψ ∇²ψ(tf) (the Lagrangian curvature of the ψ constraint, with the
    /// multiplier of the previous QP), projected onto the positive semidefinite cone.
    /// Returns (Δc, model merit, new λψ), QP iterations and seconds.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step(
        &self,
        lin: &Lin,
        mu: f64,
        rho: f64,
        lambda_psi: f64,
        tol: f64,
        stats: &mut Stats,
        hint: &mut RowHint,
    ) -> Option<Step> {
        let nc = self.nc;
        let anchored = self.anchor.is_some();
        let peak = self.objective == Objective::Peak && !anchored;
        let (i_sig, i_psi, i_t) = (nc, nc + 1, nc + 2);
        let n = nc + 2 + usize::from(peak);
        let mut qp = Qp::new(n);
        let ew = match self.objective {
            Objective::Energy => 1.0,
            Objective::Peak => self.settings.peak_energy_weight,
        } / self.e_ref;
        // The objective's Hessian and gradient: ½‖c − c0‖² with an anchor, else the
        // Gauss–Newton energy.
        let (obj_hess, obj_grad): (Vec<f64>, Vec<f64>) = if anchored {
            let eye = (0..nc * nc)
                .map(|k| if k % (nc + 1) == 0 { 1.0 } else { 0.0 })
                .collect();
            (eye, lin.anchor_offset.clone())
        } else {
            (
                lin.energy_hess.iter().map(|h| 2.0 * ew * h).collect(),
                lin.energy_grad.iter().map(|g| 2.0 * ew * g).collect(),
            )
        };
        let mut hess = nalgebra::DMatrix::from_fn(nc, nc, |a, b| obj_hess[a * nc + b]);
        if !lin.psi_hess.is_empty() && lambda_psi != 0.0 {
            hess +=
                nalgebra::DMatrix::from_fn(nc, nc, |a, b| lambda_psi * lin.psi_hess[a * nc + b]);
            let eig = hess.clone().symmetric_eigen();
            let clipped = eig.eigenvalues.map(|v| v.max(0.0));
            hess = &eig.eigenvectors
                * nalgebra::DMatrix::from_diagonal(&clipped)
                * eig.eigenvectors.transpose();
        }
        for a in 0..nc {
            for b in 0..nc {
                qp.p[a * n + b] = hess[(a, b)];
            }
            qp.p[a * n + a] += 1e-12;
            qp.q[a] = obj_grad[a];
        }
        qp.q[i_sig] = mu;
        qp.q[i_psi] = mu;
        if peak {
            qp.q[i_t] = 1.0 / self.p_ref;
        }
        let mut row = vec![0.0; n];
        let put = |qp: &mut Qp,
                   row: &mut Vec<f64>,
                   entries: &[(usize, f64)],
                   grad: Option<(&[f64], f64)>,
                   b: f64| {
            row.iter_mut().for_each(|x| *x = 0.0);
            if let Some((g, k)) = grad {
                for (r, x) in row.iter_mut().zip(g) {
                    *r = k * x;
                }
            }
            for &(i, v) in entries {
                row[i] += v;
            }
            qp.push_row(row, b);
        };
        for a in 0..nc {
            put(&mut qp, &mut row, &[(a, 1.0)], None, rho);
            put(&mut qp, &mut row, &[(a, -1.0)], None, rho);
        }
        put(&mut qp, &mut row, &[(i_sig, -1.0)], None, 0.0);
        put(&mut qp, &mut row, &[(i_psi, -1.0)], None, 0.0);
        let psi_rows = qp.rows();
        if self.family.psi_by_quadrature() {
            let g = &lin.psi_jac[..];
            put(
                &mut qp,
                &mut row,
                &[(i_psi, -1.0)],
                Some((g, 1.0)),
                -lin.psi_err,
            );
            put(
                &mut qp,
                &mut row,
                &[(i_psi, -1.0)],
                Some((g, -1.0)),
                lin.psi_err,
            );
        }
        // Constraint generation: start from the rows that are violated or nearly active,
        // solve, add every omitted row the step violates, and solve again.
        let lin_at = |g: &[f64], dc: &[f64]| g.iter().zip(dc).map(|(a, b)| a * b).sum::<f64>();
        // Rows near activity, those active (positive dual) in the previous QP, and those the
        // previous QP's step would violate from here (see [`RowHint`]): fewer re-solves.
        // Before any QP, a cold start's first step is expected to reach the trust region's
        // edge, so the rows that some point of the box |Δc| ≤ ρ violates start in it (on
        // Table I reversed with ρ = 0.5: one QP of 211 rows instead of three of 38, 131 and
        // 169; with the default ρ = `settings.rho0` = 1, one of 297 rows). A
        // replan's anchored first step stays near its start, so it begins from the band.
        let mut in_ineq: Vec<bool> = lin
            .ineq
            .iter()
            .enumerate()
            .map(|(l, v)| {
                *v > -self.settings.active_band || hint.active.get(l).copied().unwrap_or(false) || {
                    let g = &lin.ineq_jac[l * nc..(l + 1) * nc];
                    if hint.last_step.len() == nc {
                        v + lin_at(g, &hint.last_step) > -self.settings.active_band
                    } else {
                        !anchored
                            && v + rho * g.iter().map(|x| x.abs()).sum::<f64>()
                                > -self.settings.active_band
                    }
                }
            })
            .collect();
        let (mut qp_row_of, mut qp_row_index): (Vec<usize>, Vec<usize>) = (Vec::new(), Vec::new());
        // The peak epigraph only where the objective is the peak (a replan of a peak plan is
        // anchored: its objective is the smallest change, and it has no epigraph variable).
        let mut in_peak: Vec<bool> = lin
            .speeds
            .iter()
            .map(|v| peak && v.abs() > (1.0 - self.settings.active_band) * lin.peak)
            .collect();
        let mut added_ineq = vec![false; in_ineq.len()];
        let mut added_peak = vec![false; in_peak.len()];
        let sol = loop {
            for (l, v) in lin.ineq.iter().enumerate() {
                if in_ineq[l] && !added_ineq[l] {
                    let g = &lin.ineq_jac[l * nc..(l + 1) * nc];
                    qp_row_of.push(l);
                    qp_row_index.push(qp.rows());
                    put(&mut qp, &mut row, &[(i_sig, -1.0)], Some((g, 1.0)), -v);
                    added_ineq[l] = true;
                }
            }
            for (l, v) in lin.speeds.iter().enumerate() {
                if in_peak[l] && !added_peak[l] {
                    let g = &lin.speeds_jac[l * nc..(l + 1) * nc];
                    put(&mut qp, &mut row, &[(i_t, -1.0)], Some((g, 1.0)), -v);
                    put(&mut qp, &mut row, &[(i_t, -1.0)], Some((g, -1.0)), *v);
                    added_peak[l] = true;
                }
            }
            let sol = qp.solve(tol);
            stats.qp_solves += 1;
            stats.qp_iterations += sol.iterations as usize;
            stats.qp_seconds += sol.seconds;
            if self.settings.trace {
                eprintln!(
                    "qp: n {} rows {} iters {} {:.2} ms {:?}",
                    qp.n,
                    qp.rows(),
                    sol.iterations,
                    sol.seconds * 1e3,
                    sol.status
                );
            }
            if !matches!(
                sol.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            ) {
                break sol;
            }
            let dc = &sol.x[..nc];
            let mut more = false;
            for (l, v) in lin.ineq.iter().enumerate() {
                if !in_ineq[l]
                    && v + lin_at(&lin.ineq_jac[l * nc..(l + 1) * nc], dc) > sol.x[i_sig] + 1e-12
                {
                    in_ineq[l] = true;
                    more = true;
                }
            }
            if peak {
                for (l, v) in lin.speeds.iter().enumerate() {
                    if !in_peak[l]
                        && (v + lin_at(&lin.speeds_jac[l * nc..(l + 1) * nc], dc)).abs()
                            > sol.x[i_t] + 1e-12
                    {
                        in_peak[l] = true;
                        more = true;
                    }
                }
            }
            if !more {
                break sol;
            }
        };
        let ok = matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) && sol.x.iter().all(|v| v.is_finite());
        if !ok {
            return None;
        }
        hint.active.clear();
        hint.active.resize(lin.ineq.len(), false);
        for (&l, &r) in qp_row_of.iter().zip(&qp_row_index) {
            hint.active[l] = sol.z[r] > self.settings.active_dual;
        }
        let x = sol.x;
        let dc = x[..nc].to_vec();
        hint.last_step.clone_from(&dc);
        // Model merit at the step.
        let mut quad = 0.0;
        for a in 0..nc {
            let mut pa = 0.0;
            for b in 0..nc {
                pa += lin.energy_hess[a * nc + b] * dc[b];
            }
            quad += dc[a] * (pa + 2.0 * lin.energy_grad[a]);
        }
        let energy_model = (lin.energy + quad) * ew;
        let obj_model = if anchored {
            // Exact: the objective is quadratic in c.
            let moved = lin.anchor_offset.iter().zip(&dc).map(|(o, d)| o + d);
            0.5 * moved.map(|v| v * v).sum::<f64>()
        } else {
            match self.objective {
                Objective::Energy => energy_model,
                Objective::Peak => x[i_t] / self.p_ref + energy_model,
            }
        };
        // The Lagrangian curvature term of the model: ½ λ Δcᵀ ∇²ψ Δc is part of ψ's
        // second-order model, not of the objective; the merit model keeps the linear ψ.
        let model = obj_model + mu * (x[i_sig].max(0.0) + x[i_psi].max(0.0));
        let lambda = if self.family.psi_by_quadrature() {
            sol.z[psi_rows] - sol.z[psi_rows + 1]
        } else {
            0.0
        };
        Some(Step { dc, model, lambda })
    }
}

/// What the previous QP tells the next one about its rows: which were active (positive
/// dual), and the step it took. The active set changes little from one step to the next, and
/// steps often continue in the same direction: rows active in the previous QP, or violated
/// (within the band) by the previous step taken from the current iterate, start in the QP,
/// so that fewer re-solves are needed.
#[derive(Default)]
pub(super) struct RowHint {
    pub(super) active: Vec<bool>,
    pub(super) last_step: Vec<f64>,
}

/// A QP step: Δc, the model merit there and the new ψ multiplier.
pub(super) struct Step {
    pub(super) dc: Vec<f64>,
    pub(super) model: f64,
    pub(super) lambda: f64,
}

/// Statistics of one SCP run.
#[derive(Default)]
pub(super) struct Stats {
    pub(super) iterations: usize,
    pub(super) qp_solves: usize,
    pub(super) qp_iterations: usize,
    pub(super) qp_seconds: f64,
    pub(super) hit_iteration_limit: bool,
    /// The run stopped at its first feasible iterate (no polishing).
    pub(super) first_feasible: bool,
}
