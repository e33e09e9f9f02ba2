//! Linearisation of the problem at an iterate: the state and pointwise quantities at every
//! node with their Jacobians in the coefficients, ψ(tf) and the energy by quadrature with
//! their Gauss–Newton pieces, and the normalised constraint rows (θ3 range, Euler margin,
//! ḟ13 or D margin, speed and acceleration limits) with their gradients; the objective and
//! the exact-penalty merit built from them.

use nalgebra::Vector3;

use super::transcribe::{Node, Problem};
use crate::flatness::FlatJet;
use crate::math::parabola_vertex;
use crate::planner::point::{point, Order, Point};
use crate::planner::{Objective, Regularity};
use crate::trajectory::Family;

/// A sample: state s = (θ, φ, θ3, θ̇, φ̇, θ̇3) and the pointwise quantities; its Jacobian
/// in the coefficients (6 × nc, row-major) goes to a buffer of the caller's.
pub(super) struct Sample {
    pub(super) s: [f64; 6],
    pub(super) point: Point,
}

/// Values (and optionally gradients) of everything the merit function needs at one iterate.
pub(super) struct Lin {
    pub(super) energy: f64,
    pub(super) peak: f64,
    /// Normalised inequality values (≤ 0 is satisfied) and gradients (row-major).
    pub(super) ineq: Vec<f64>,
    pub(super) ineq_jac: Vec<f64>,
    /// Normalised speeds of the peak set at the samples and gradients.
    pub(super) speeds: Vec<f64>,
    pub(super) speeds_jac: Vec<f64>,
    /// Gauss–Newton pieces of the energy: Σ w g gᵀ and Σ w r g.
    pub(super) energy_hess: Vec<f64>,
    pub(super) energy_grad: Vec<f64>,
    pub(super) psi_err: f64,
    pub(super) psi_jac: Vec<f64>,
    /// Hessian of ψ(tf) in the coefficients (Angles family).
    pub(super) psi_hess: Vec<f64>,
    /// With an anchor c0: c − c0.
    pub(super) anchor_offset: Vec<f64>,
}

impl Lin {
    pub(super) fn violation(&self) -> f64 {
        self.ineq.iter().fold(0.0f64, |m, v| m.max(*v))
    }
}

impl Problem {
    /// Channel jets (value, d/dt, d²/dt²) at a node, and their rows in coefficient space.
    pub(super) fn channel(&self, node: &Node, c: &[f64], ch: usize) -> [f64; 3] {
        let mut v = node.herm[ch];
        let off = self.offsets[ch];
        for (k, b) in node.free[ch].iter().enumerate() {
            for o in 0..3 {
                v[o] += c[off + k] * b[o];
            }
        }
        v
    }

    /// The sample at `node` up to `order`; with gradients its Jacobian is written to `jac`
    /// (6 × nc, row-major; left alone for [`Order::Values`]).
    pub(super) fn sample(
        &self,
        node: &Node,
        c: &[f64],
        order: Order,
        jac: &mut [f64],
    ) -> Option<Sample> {
        let nc = self.nc;
        let want_jac = order != Order::Values;
        let jets = [
            self.channel(node, c, 0),
            self.channel(node, c, 1),
            self.channel(node, c, 2),
        ];
        if want_jac {
            jac[..6 * nc].iter_mut().for_each(|x| *x = 0.0);
        }
        // Row of channel `ch`, derivative order `o`, scaled by `k`, added into state row `r`.
        let add_row = |jac: &mut [f64], r: usize, ch: usize, o: usize, k: f64| {
            if want_jac {
                let off = self.offsets[ch];
                for (j, b) in node.free[ch].iter().enumerate() {
                    jac[r * nc + off + j] += k * b[o];
                }
            }
        };
        let s = match self.family {
            Family::Angles => {
                for (r, (ch, o)) in [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
                    .iter()
                    .enumerate()
                {
                    add_row(jac, r, *ch, *o, 1.0);
                }
                [
                    jets[0][0], jets[1][0], jets[2][0], jets[0][1], jets[1][1], jets[2][1],
                ]
            }
            Family::Sphere => {
                let p = self.frame.point(jets[0][0], jets[1][0]);
                let [th, ph] = p.jets(jets[0], jets[1]);
                if want_jac {
                    let (cd, ad) = (jets[0][1], jets[1][1]);
                    // θ, φ (rows 0, 1) and their rates (rows 3, 4) through the map's partials.
                    for i in 0..2 {
                        add_row(jac, i, 0, 0, p.d[i][0]);
                        add_row(jac, i, 1, 0, p.d[i][1]);
                        add_row(jac, 3 + i, 0, 0, p.dd[i][0][0] * cd + p.dd[i][0][1] * ad);
                        add_row(jac, 3 + i, 1, 0, p.dd[i][1][0] * cd + p.dd[i][1][1] * ad);
                        add_row(jac, 3 + i, 0, 1, p.d[i][0]);
                        add_row(jac, 3 + i, 1, 1, p.d[i][1]);
                    }
                    add_row(jac, 2, 2, 0, 1.0);
                    add_row(jac, 5, 2, 1, 1.0);
                }
                [th[0], ph[0], jets[2][0], th[1], ph[1], jets[2][1]]
            }
            Family::FlatOutputs => {
                let z = [
                    jets[0][0], jets[1][0], jets[2][0], jets[0][1], jets[1][1], jets[2][1],
                    jets[0][2], jets[1][2], jets[2][2],
                ];
                let (t3, t3d) = self.flat_theta3(&z)?;
                for (r, (ch, o)) in [(0, (0, 0)), (1, (1, 0)), (3, (0, 1)), (4, (1, 1))] {
                    add_row(jac, r, ch, o, 1.0);
                }
                if want_jac {
                    // (θ3, θ̇3) as functions of z by central differences, chained to the coefficients.
                    for zi in [0usize, 1, 3, 4, 5, 6, 7, 8] {
                        let h = 1e-6 * z[zi].abs().max(if zi < 3 { 1.0 } else { 1e-2 });
                        let (mut zp, mut zm) = (z, z);
                        zp[zi] += h;
                        zm[zi] -= h;
                        let (a, b) = (self.flat_theta3(&zp)?, self.flat_theta3(&zm)?);
                        let (g3, g3d) = ((a.0 - b.0) / (2.0 * h), (a.1 - b.1) / (2.0 * h));
                        let (ch, o) = (zi % 3, zi / 3);
                        add_row(jac, 2, ch, o, g3);
                        add_row(jac, 5, ch, o, g3d);
                    }
                }
                [z[0], z[1], t3, z[3], z[4], t3d]
            }
        };
        let point = point(&self.dev, &s, order)?;
        Some(Sample { s, point })
    }

    /// θ3 and θ̇3 from the flat jet z = (y, ẏ, ÿ) channel-major by derivative (eq. 15, 14).
    pub(super) fn flat_theta3(&self, z: &[f64; 9]) -> Option<(f64, f64)> {
        let jet = FlatJet {
            y: Vector3::new(z[0], z[1], z[2]),
            yd: Vector3::new(z[3], z[4], z[5]),
            ydd: Vector3::new(z[6], z[7], z[8]),
        };
        let st = self.dev.from_flat(&jet).ok()?;
        Some((st.posture[3], st.rates[2]))
    }

    /// The coefficients that state row `r` of a sample's Jacobian can depend on: its own
    /// channel's, except θ3 and θ̇3 of the flat-output family (through eq. 15, all).
    pub(super) fn state_columns(&self, r: usize) -> core::ops::Range<usize> {
        let ch = r % 3;
        if self.family == Family::FlatOutputs && ch == 2 {
            return 0..self.nc;
        }
        if self.family == Family::Sphere && ch < 2 {
            // θ, φ and their rates depend on both χ and α.
            return self.offsets[0]..self.offsets[1] + self.bases[1].n_free;
        }
        self.offsets[ch]..self.offsets[ch] + self.bases[ch].n_free
    }

    /// Gradient row (nc) of a pointwise quantity with state gradient `g`, through a sample's
    /// Jacobian `jac`.
    pub(super) fn chain(&self, jac: &[f64], g: &[f64; 6], out: &mut [f64]) {
        let nc = self.nc;
        out.iter_mut().for_each(|x| *x = 0.0);
        for (r, gr) in g.iter().enumerate() {
            if *gr != 0.0 {
                let cols = self.state_columns(r);
                for (o, j) in out[cols.clone()]
                    .iter_mut()
                    .zip(&jac[r * nc + cols.start..r * nc + cols.end])
                {
                    *o += gr * j;
                }
            }
        }
    }

    /// Everything the merit function and the QP need at `c`: objective pieces, ψ(tf), and
    /// the constraints at the samples plus the θ3 range at the extra times `extra` (the
    /// extrema of θ3 found by [`Problem::theta3_extrema`]).
    pub(super) fn linearize(&self, c: &[f64], want_jac: bool, extra: &[Node]) -> Option<Lin> {
        let nc = self.nc;
        // Rows: per sample θ3 (2), θ (2), ḟ13 and 2 per speed limit; 2 per extra node.
        let limited = self
            .limits
            .speed
            .iter()
            .chain(&self.limits.accel)
            .flatten()
            .count();
        let rows = self.samples.len() * (5 + 2 * limited) + 2 * extra.len();
        let mut lin = Lin {
            energy: 0.0,
            peak: 0.0,
            ineq: Vec::with_capacity(rows),
            ineq_jac: Vec::with_capacity(if want_jac { rows * nc } else { 0 }),
            speeds: Vec::new(),
            speeds_jac: Vec::new(),
            energy_hess: if want_jac {
                vec![0.0; nc * nc]
            } else {
                Vec::new()
            },
            energy_grad: if want_jac { vec![0.0; nc] } else { Vec::new() },
            psi_err: 0.0,
            psi_jac: if want_jac { vec![0.0; nc] } else { Vec::new() },
            // A replan's steps are small corrections: Gauss–Newton on ψ, no Hessian.
            psi_hess: if want_jac && self.family == Family::Angles && self.anchor.is_none() {
                vec![0.0; nc * nc]
            } else {
                Vec::new()
            },
            anchor_offset: self.anchor.as_ref().map_or_else(Vec::new, |c0| {
                c.iter().zip(c0).map(|(a, b)| a - b).collect()
            }),
        };
        let mut row = vec![0.0; nc];
        let mut jac = vec![0.0; 6 * nc];
        // Buffers of the acceleration rows' two stencil points (none without such limits).
        let pair_len = if self.accel_nodes.is_empty() { 0 } else { nc };
        let mut jac_pair = [vec![0.0; 6 * pair_len], vec![0.0; 6 * pair_len]];
        let mut row_pair = [vec![0.0; pair_len], vec![0.0; pair_len]];
        let (quad_order, sample_order) = match (want_jac, lin.psi_hess.is_empty()) {
            (false, _) => (Order::Values, Order::Values),
            (true, true) => (Order::Gradients, Order::Gradients),
            (true, false) => (Order::Hessian, Order::Gradients),
        };
        // Quadrature nodes: ψ(tf) and the energy.
        let mut psi = self.psi0;
        for node in &self.quad {
            let smp = self.sample(node, c, quad_order, &mut jac)?;
            let p = &smp.point;
            psi += node.weight * p.psi_dot;
            if want_jac && self.family.psi_by_quadrature() {
                self.chain(&jac, &p.g_psi_dot, &mut row);
                for (a, b) in lin.psi_jac.iter_mut().zip(&row) {
                    *a += node.weight * b;
                }
                // Sᵀ H S with S the state Jacobian (upper triangle), over the nonzeros of H
                // and the columns where each row of S can be nonzero.
                if !lin.psi_hess.is_empty() {
                    for i in 0..6 {
                        for j in 0..6 {
                            let h = p.h_psi_dot[i * 6 + j];
                            if h == 0.0 {
                                continue;
                            }
                            let cols_j = self.state_columns(j);
                            for a in self.state_columns(i) {
                                let sa = node.weight * h * jac[i * nc + a];
                                for b in a.max(cols_j.start)..cols_j.end {
                                    lin.psi_hess[a * nc + b] += sa * jac[j * nc + b];
                                }
                            }
                        }
                    }
                }
            }
            for i in 0..3 {
                lin.energy += node.weight * p.speeds[i] * p.speeds[i];
                // With an anchor the energy is only reported, not minimised.
                if want_jac && self.anchor.is_none() {
                    self.chain(&jac, &p.g_speeds[i], &mut row);
                    let w = node.weight;
                    for a in 0..nc {
                        lin.energy_grad[a] += w * p.speeds[i] * row[a];
                        if row[a] != 0.0 {
                            for b in a..nc {
                                lin.energy_hess[a * nc + b] += w * row[a] * row[b];
                            }
                        }
                    }
                }
            }
        }
        if want_jac {
            for a in 0..nc {
                for b in 0..a {
                    lin.energy_hess[a * nc + b] = lin.energy_hess[b * nc + a];
                    if !lin.psi_hess.is_empty() {
                        lin.psi_hess[a * nc + b] = lin.psi_hess[b * nc + a];
                    }
                }
            }
        }
        lin.psi_err = if self.family.psi_by_quadrature() {
            psi - self.psi_target
        } else {
            0.0
        };
        // Constraint samples.
        let (lo, hi) = self.limits.theta3;
        let range = hi - lo;
        let theta_bound = core::f64::consts::FRAC_PI_2 - self.limits.euler_margin;
        let push = |lin: &mut Lin, value: f64, grad: &[f64], scale: f64| {
            lin.ineq.push(value);
            if want_jac {
                lin.ineq_jac.extend(grad.iter().map(|g| g * scale));
            }
        };
        let mut g6 = [0.0; 6];
        for (idx, node) in self.samples.iter().enumerate() {
            let smp = self.sample(node, c, sample_order, &mut jac)?;
            let s = &smp.s;
            let p = &smp.point;
            // θ3 range.
            let unit = |k: usize| {
                let mut g = [0.0; 6];
                g[k] = 1.0;
                g
            };
            if want_jac {
                self.chain(&jac, &unit(2), &mut row);
            }
            let (back_lo, back_hi) = self.theta3_backoff(node.tau);
            let (lo_b, hi_b) = (lo + back_lo, hi - back_hi);
            push(&mut lin, (lo_b - s[2]) / range, &row, -1.0 / range);
            push(&mut lin, (s[2] - hi_b) / range, &row, 1.0 / range);
            // Euler margin on θ.
            if want_jac {
                self.chain(&jac, &unit(0), &mut row);
            }
            let theta_backed_off = theta_bound - self.theta_backoff(node.tau);
            push(&mut lin, s[0] - theta_backed_off, &row, 1.0);
            push(&mut lin, -s[0] - theta_backed_off, &row, -1.0);
            // ḟ13 (or D) keeps its sign with a margin.
            let (kept, g_kept) = match self.regularity {
                Regularity::DSign => (p.d, &p.g_d),
                _ => (p.f13_dot, &p.g_f13_dot),
            };
            if want_jac {
                self.chain(&jac, g_kept, &mut row);
            }
            let need = node.need;
            let k = -self.flat_sign / need;
            let required = need * (1.0 + self.settings.flat_backoff);
            push(&mut lin, (required - self.flat_sign * kept) / need, &row, k);
            // Speed limits and the peak set.
            for i in 0..3 {
                let limited = self.limits.speed[i];
                let peak = self.peak_scale[i];
                if limited.is_none() && (peak.is_none() || self.objective != Objective::Peak) {
                    continue;
                }
                g6.copy_from_slice(&p.g_speeds[i]);
                if want_jac {
                    self.chain(&jac, &g6, &mut row);
                }
                if let Some(l) = limited {
                    let lb = l * (1.0 - self.settings.backoff);
                    push(&mut lin, (p.speeds[i] - lb) / l, &row, 1.0 / l);
                    push(&mut lin, (-p.speeds[i] - lb) / l, &row, -1.0 / l);
                }
                if let (Some(scale), Objective::Peak) = (peak, self.objective) {
                    lin.speeds.push(p.speeds[i] / scale);
                    lin.peak = lin.peak.max((p.speeds[i] / scale).abs());
                    if want_jac {
                        lin.speeds_jac.extend(row.iter().map(|g| g / scale));
                    }
                }
            }
            // Acceleration limits: central differences of the speeds, rows likewise.
            if let Some(([before, after], dt)) = self.accel_nodes.get(idx) {
                let [jac_b, jac_a] = &mut jac_pair;
                let b = self.sample(before, c, sample_order, jac_b)?;
                let a = self.sample(after, c, sample_order, jac_a)?;
                for i in 0..3 {
                    let Some(l) = self.limits.accel[i] else {
                        continue;
                    };
                    let accel = (a.point.speeds[i] - b.point.speeds[i]) / dt;
                    if want_jac {
                        let [row_b, row_a] = &mut row_pair;
                        self.chain(jac_b, &b.point.g_speeds[i], row_b);
                        self.chain(jac_a, &a.point.g_speeds[i], row_a);
                        for ((r, x), y) in row.iter_mut().zip(row_a.iter()).zip(row_b.iter()) {
                            *r = (x - y) / dt;
                        }
                    }
                    let lb = l * (1.0 - self.settings.backoff);
                    push(&mut lin, (accel - lb) / l, &row, 1.0 / l);
                    push(&mut lin, (-accel - lb) / l, &row, -1.0 / l);
                }
            }
        }
        // θ3 at its own extrema between the samples (exact rows: θ3 is a channel).
        for node in extra {
            let (back_lo, back_hi) = self.theta3_backoff(node.tau);
            let (lo_b, hi_b) = (lo + back_lo, hi - back_hi);
            let t3 = self.channel(node, c, 2)[0];
            if want_jac {
                row.iter_mut().for_each(|x| *x = 0.0);
                let off = self.offsets[2];
                for (j, b) in node.free[2].iter().enumerate() {
                    row[off + j] = b[0];
                }
            }
            push(&mut lin, (lo_b - t3) / range, &row, -1.0 / range);
            push(&mut lin, (t3 - hi_b) / range, &row, 1.0 / range);
        }
        Some(lin)
    }

    /// Times of the local extrema of θ3 that come within 5 % of the range of a bound, for the
    /// Angles family (θ3 is a polynomial channel there): a dense scan of the polynomial, then
    /// the parabolic vertex. Between the samples such a peak can otherwise overshoot.
    pub(super) fn theta3_extrema(&self, c: &[f64]) -> Vec<f64> {
        if self.family == Family::FlatOutputs {
            return Vec::new();
        }
        let off = self.offsets[2];
        let poly = self.bases[2].compose(&c[off..off + self.bases[2].n_free]);
        let (lo, hi) = self.limits.theta3;
        let near = 0.05 * (hi - lo);
        let n = 400;
        let v: Vec<f64> = (0..=n).map(|k| poly.eval(k as f64 / n as f64)[0]).collect();
        let mut out = Vec::new();
        for k in 1..n {
            let (a, b, d) = (v[k - 1], v[k], v[k + 1]);
            let peak = b >= a && b >= d && b > hi - near;
            let dip = b <= a && b <= d && b < lo + near;
            if peak || dip {
                let x = [(k - 1) as f64, k as f64, (k + 1) as f64].map(|i| i / n as f64);
                out.push(parabola_vertex(x, [a, b, d]).unwrap_or(x[1]));
            }
        }
        out
    }

    /// The smallest change of `c` that zeroes the linearised ψ(tf) error `psi_err` along the
    /// gradient `g` = ∂ψ(tf)/∂c: Δc = −e g/‖g‖² (one Gauss–Newton step on ψ alone, the least
    /// change in the anchored objective ½‖c − c0‖²), with the values at the new iterate
    /// (`None` if it touches a singular set or g = 0). For a replan whose iterate already
    /// meets the constraints, with ψ(tf) close: the quadratic convergence of that step usually
    /// finishes it without a QP; and, with the gradient of the iterate, for a trial step of
    /// the SCP (its second-order correction). The caller accepts the new point only if it
    /// meets the constraints too.
    pub(super) fn psi_projection(
        &self,
        c: &[f64],
        psi_err: f64,
        g: &[f64],
        extra: &[Node],
    ) -> Option<(Vec<f64>, Lin)> {
        let gg: f64 = g.iter().map(|x| x * x).sum();
        if !(self.family.psi_by_quadrature() && gg > 0.0 && gg.is_finite()) {
            return None;
        }
        let k = -psi_err / gg;
        let projected: Vec<f64> = c.iter().zip(g).map(|(a, b)| a + k * b).collect();
        let at = self.linearize(&projected, false, extra)?;
        Some((projected, at))
    }

    /// A start from which ψ(tf) can be steered, for a path that stands still: a drop at
    /// rest at both ends whose (θ, φ, θ3) ends coincide (a pure turn of ψ) starts on the
    /// constant path, where ∂ψ(tf)/∂c = 0. ψ is turned by the geometric phase of the path
    /// (eq. 7 integrated with the ends fixed), which is quadratic in a small change Δc of
    /// it, so no linearisation there moves ψ and the SCP stops at once. `lin`, the values
    /// at `c` with gradients, gives the quadratic model
    /// ψ(c + s v) − ψf ≈ e + (∇ψ·v) s + ½ λ s² along the unit eigenvectors v of ∇²ψ(tf):
    /// the start is c + s v for the eigenvector whose eigenvalue λ has the turn's sign and
    /// the largest |λ| (the shortest such step), at the root s of least |s|. `None` in the
    /// Sphere family (no ∇²ψ), or when no eigenvalue turns ψ the right way.
    pub(super) fn quadratic_start(&self, c: &[f64], lin: &Lin) -> Option<Vec<f64>> {
        let n = self.nc;
        if lin.psi_hess.len() != n * n || lin.psi_jac.len() != n || !lin.psi_err.is_finite() {
            return None;
        }
        let h = nalgebra::DMatrix::from_fn(n, n, |a, b| lin.psi_hess[a * n + b]);
        let eig = nalgebra::SymmetricEigen::new(h);
        let e = lin.psi_err;
        let k = (0..n)
            .filter(|&k| eig.eigenvalues[k] * e < 0.0 && eig.eigenvalues[k].is_finite())
            .max_by(|&a, &b| {
                eig.eigenvalues[a]
                    .abs()
                    .total_cmp(&eig.eigenvalues[b].abs())
            })?;
        let (lambda, v) = (eig.eigenvalues[k], eig.eigenvectors.column(k));
        let b: f64 = v.iter().zip(&lin.psi_jac).map(|(x, g)| x * g).sum();
        // ½ λ s² + b s + e = 0 has real roots since λ e < 0.
        let root = (b * b - 2.0 * lambda * e).sqrt();
        let s = [(-b + root) / lambda, (-b - root) / lambda]
            .into_iter()
            .min_by(|x, y| x.abs().total_cmp(&y.abs()))?;
        let start: Vec<f64> = c.iter().zip(v.iter()).map(|(a, x)| a + s * x).collect();
        start.iter().all(|x| x.is_finite()).then_some(start)
    }

    pub(super) fn objective_value(&self, lin: &Lin) -> f64 {
        if self.anchor.is_some() {
            return 0.5 * lin.anchor_offset.iter().map(|d| d * d).sum::<f64>();
        }
        match self.objective {
            Objective::Energy => lin.energy / self.e_ref,
            Objective::Peak => {
                lin.peak / self.p_ref + self.settings.peak_energy_weight * lin.energy / self.e_ref
            }
        }
    }

    pub(super) fn merit(&self, lin: &Lin, mu: f64) -> f64 {
        self.objective_value(lin) + mu * (lin.violation() + lin.psi_err.abs())
    }
}
