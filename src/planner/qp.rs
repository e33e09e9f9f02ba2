//! A dense convex QP handed to Clarabel: minimise ½xᵀPx + qᵀx subject to Gx ≤ h.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Dense QP data; P is symmetric (only its upper triangle is passed on).
pub(crate) struct Qp {
    pub n: usize,
    pub p: Vec<f64>,
    pub q: Vec<f64>,
    /// Row-major inequality matrix, `m × n`.
    pub g: Vec<f64>,
    pub h: Vec<f64>,
}

/// What one QP solve returned.
pub(crate) struct QpSolution {
    pub x: Vec<f64>,
    /// Dual variables of the rows (≥ 0).
    pub z: Vec<f64>,
    pub status: SolverStatus,
    pub iterations: u32,
    pub seconds: f64,
}

impl Qp {
    pub fn new(n: usize) -> Self {
        Qp {
            n,
            p: vec![0.0; n * n],
            q: vec![0.0; n],
            g: Vec::new(),
            h: Vec::new(),
        }
    }

    /// Append the row `row · x ≤ bound`.
    pub fn push_row(&mut self, row: &[f64], bound: f64) {
        debug_assert_eq!(row.len(), self.n);
        self.g.extend_from_slice(row);
        self.h.push(bound);
    }

    pub fn rows(&self) -> usize {
        self.h.len()
    }

    fn csc(rows: usize, cols: usize, at: impl Fn(usize, usize) -> f64) -> CscMatrix<f64> {
        let mut colptr = Vec::with_capacity(cols + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for c in 0..cols {
            for r in 0..rows {
                let v = at(r, c);
                if v != 0.0 {
                    rowval.push(r);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        CscMatrix::new(rows, cols, colptr, rowval, nzval)
    }

    /// Solve to Clarabel's gap and feasibility tolerance `tol`.
    pub fn solve(&self, tol: f64) -> QpSolution {
        let n = self.n;
        let m = self.rows();
        let p = Self::csc(n, n, |r, c| if r <= c { self.p[r * n + c] } else { 0.0 });
        let g = Self::csc(m, n, |r, c| self.g[r * n + c]);
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .iterative_refinement_enable(false)
            .build()
            .expect("valid Clarabel settings");
        let start = std::time::Instant::now();
        match DefaultSolver::new(&p, &self.q, &g, &self.h, &cones, settings) {
            Ok(mut solver) => {
                solver.solve();
                QpSolution {
                    x: solver.solution.x.clone(),
                    z: solver.solution.z.clone(),
                    status: solver.solution.status,
                    iterations: solver.solution.iterations,
                    seconds: start.elapsed().as_secs_f64(),
                }
            }
            Err(_) => QpSolution {
                x: vec![0.0; n],
                z: vec![0.0; m],
                status: SolverStatus::NumericalError,
                iterations: 0,
                seconds: start.elapsed().as_secs_f64(),
            },
        }
    }
}
