//! In-flight identification of the kinematics K = A⁻¹B (eq. 5–6) from a gyro and the
//! actuators' encoders, allocation-free and `no_std`.
//!
//! Only K enters the kinematics: H = A ω0 + B θ̇r = 0 (eq. 5) gives ω0 = −K θ̇r
//! (docs/theory.md §6). A device measures both sides — the body rates ω0 with a gyro, the
//! actuator speeds θ̇r with encoders — so every sample gives three equations linear in K's nine
//! entries. A gyro also has a bias b (constant over a fall), so the model of a sample is
//!
//! ```text
//! ω_measured = −K θ̇r + b + ε,   ε ~ N(0, σ² I),
//! ```
//!
//! twelve unknowns Θ = [−K | b] with one regressor x = (θ̇1, θ̇2, θ̇3, 1) shared by the three
//! rows. [`KinematicsEstimator`] is the Bayesian least-squares estimate of Θ with a Gaussian
//! prior at the nominal model: column j of K with standard deviation
//! `prior_rel_std` · |K_nominal e_j| per entry, the bias with `bias_prior_std`. It keeps the
//! square-root information form: an upper-triangular U (4 × 4) with UᵀU = the information
//! matrix of the regressor scaled by the prior's standard deviations (z_j = x_j s_j, so the
//! prior's information is I) and the matching right-hand side d (4 × 3). A sample is rotated
//! into (U, d) by four Givens rotations — no normal equations, whose squared condition number
//! would cost digits when the actuators move nearly in proportion early in a plan — and the
//! estimate, a triangular solve U Θᵀ = d, is formed only when asked for. With the prior this
//! is exactly recursive least squares without forgetting (K is constant over a fall) started
//! at the nominal model; what each rotation leaves over is the sample's residual, whose sum
//! is the fit's weighted residual.
//!
//! # Confidence and excitation
//!
//! The posterior covariance of each row of Θ (scaled) is σ² (σ² I + Σ z zᵀ)⁻¹: its diagonal
//! says, per column of K, how far the data have narrowed the prior. A direction the actuators
//! have not moved keeps its prior: that is the excitation check. σ is the larger of the
//! configured gyro noise and the residual scatter of the fit (so a noisier sensor than
//! configured widens the reported uncertainty instead of hiding it). [`Identified::trusted`]
//! holds when every column's relative standard deviation is at most `trust_rel_std` and at
//! least `min_samples` samples were seen.
//!
//! What a replan needs is the body rates K predicts for the speeds it will command, not every
//! column to the same precision: the hinge turns at a few rad/s against thousands on the
//! rotors, so its column is known far less well and matters far less. The trust test is
//! therefore on the predicted rates: with x the RMS speeds seen so far,
//! σ(K̂ x) / |K̂ x| ≤ `trust_rel_std` (σ² = Σ_j var(K_ij) x_j², averaged over the rows i).

use nalgebra::{Matrix3, Matrix4, Matrix4x3, Vector3, Vector4};

use crate::error::{Error, Result};
use crate::math::sqrt;
use crate::validate::positive;

/// How the estimator weighs its prior and the data, and when it trusts its estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Prior standard deviation of each entry of column j of K, relative to |K_nominal e_j|.
    /// Default 0.2 (a model off by a few percent is well inside).
    pub prior_rel_std: f64,
    /// Prior standard deviation of each component of the gyro bias (rad/s). Default 0.02
    /// (about 1 deg/s).
    pub bias_prior_std: f64,
    /// Standard deviation of the gyro's noise per axis and sample (rad/s). Default 3e-3
    /// (0.17 deg/s, a MEMS gyro sampled at 1 kHz).
    pub gyro_noise: f64,
    /// The estimate is trusted once the body rates it predicts for the speeds seen so far
    /// are known to this relative standard deviation. Default 2e-3.
    pub trust_rel_std: f64,
    /// ... and at least this many samples were seen. Default 20.
    pub min_samples: u32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            prior_rel_std: 0.2,
            bias_prior_std: 0.02,
            gyro_noise: 3e-3,
            trust_rel_std: 2e-3,
            min_samples: 20,
        }
    }
}

impl EstimatorConfig {
    /// Every standard deviation positive and finite.
    pub fn validate(&self) -> Result<()> {
        for (what, v) in [
            ("estimator prior_rel_std", self.prior_rel_std),
            ("estimator bias_prior_std", self.bias_prior_std),
            ("estimator gyro_noise", self.gyro_noise),
            ("estimator trust_rel_std", self.trust_rel_std),
        ] {
            positive(what, v)?;
        }
        Ok(())
    }
}

/// The estimate at some time: K, the gyro bias and how well they are known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Identified {
    /// K = A⁻¹B, ω0 = −K θ̇r.
    pub k: Matrix3<f64>,
    /// Gyro bias (rad/s).
    pub bias: Vector3<f64>,
    /// 1σ of each column of K's entries, relative to the nominal column's size.
    pub k_rel_std: [f64; 3],
    /// 1σ of each bias component (rad/s).
    pub bias_std: f64,
    /// 1σ of the body rates K̂ predicts for the RMS speeds seen so far, relative to their
    /// size (1 before any motion).
    pub rate_rel_std: f64,
    /// σ used for the covariance: the larger of the configured gyro noise and the fit's
    /// residual scatter (rad/s).
    pub noise_std: f64,
    /// Samples seen.
    pub samples: u32,
    /// `rate_rel_std` ≤ `trust_rel_std` and `samples` ≥ `min_samples`.
    pub trusted: bool,
}

/// Recursive identification of K and the gyro bias (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicsEstimator {
    config: EstimatorConfig,
    /// Prior standard deviations s_j of the parameters of regressor j (K's columns, bias).
    scale: Vector4<f64>,
    /// Prior mean of Θᵀ in scaled coordinates (4 × 3), for [`KinematicsEstimator::reset`].
    prior: Matrix4x3<f64>,
    /// Square-root information (upper triangular): UᵀU = I + Σ z zᵀ/σ².
    u: Matrix4<f64>,
    /// Uᵀ d = prior + Σ z yᵀ/σ².
    d: Matrix4x3<f64>,
    /// Σ of the squared residuals the rotations leave (weighted by 1/σ²).
    residual: f64,
    /// Σ θ̇r_j² per actuator.
    speed_squares: Vector3<f64>,
    samples: u32,
}

impl KinematicsEstimator {
    /// An estimator with its prior at `nominal_k` (K of the nominal model) and zero bias.
    pub fn new(nominal_k: &Matrix3<f64>, config: EstimatorConfig) -> Result<Self> {
        config.validate()?;
        let mut scale = Vector4::repeat(config.bias_prior_std);
        for j in 0..3 {
            let size = nominal_k.column(j).norm();
            if !(size.is_finite() && size > 0.0) {
                return Err(Error::InvalidParameter {
                    what: "nominal K column",
                    value: size,
                    reason: "each column of the nominal K must be finite and non-zero",
                });
            }
            scale[j] = config.prior_rel_std * size;
        }
        let mut prior = Matrix4x3::zeros();
        for j in 0..3 {
            for i in 0..3 {
                prior[(j, i)] = -nominal_k[(i, j)] / scale[j];
            }
        }
        Ok(KinematicsEstimator {
            config,
            scale,
            prior,
            u: Matrix4::identity(),
            d: prior,
            residual: 0.0,
            speed_squares: Vector3::zeros(),
            samples: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Forget the data (keep the prior).
    pub fn reset(&mut self) {
        self.u = Matrix4::identity();
        self.d = self.prior;
        self.residual = 0.0;
        self.speed_squares = Vector3::zeros();
        self.samples = 0;
    }

    /// Samples seen.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Add one sample: the gyro's body rates ω (rad/s) and the encoders' actuator speeds
    /// θ̇r (rad/s) at the same instant. A sample with a non-finite value is ignored and
    /// reported as `false`.
    #[inline]
    pub fn update(&mut self, omega: &Vector3<f64>, speeds: &Vector3<f64>) -> bool {
        let w = 1.0 / self.config.gyro_noise;
        let mut z = [
            speeds[0] * self.scale[0] * w,
            speeds[1] * self.scale[1] * w,
            speeds[2] * self.scale[2] * w,
            self.scale[3] * w,
        ];
        let mut y = [omega[0] * w, omega[1] * w, omega[2] * w];
        if !(z.iter().chain(y.iter()).all(|x| x.is_finite())) {
            return false;
        }
        // Rotate the row [z | y] into [U | d], one column at a time.
        for j in 0..4 {
            let (a, b) = (self.u[(j, j)], z[j]);
            if b == 0.0 {
                continue;
            }
            let h = hypot(a, b);
            let (c, s) = (a / h, b / h);
            self.u[(j, j)] = h;
            for l in j + 1..4 {
                let (ul, zl) = (self.u[(j, l)], z[l]);
                self.u[(j, l)] = c * ul + s * zl;
                z[l] = c * zl - s * ul;
            }
            for i in 0..3 {
                let (dl, yl) = (self.d[(j, i)], y[i]);
                self.d[(j, i)] = c * dl + s * yl;
                y[i] = c * yl - s * dl;
            }
        }
        self.residual += y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
        self.speed_squares += speeds.component_mul(speeds);
        self.samples = self.samples.saturating_add(1);
        true
    }

    /// The estimate now (a 4 × 4 triangular solve). Before any sample it is the prior.
    pub fn estimate(&self) -> Identified {
        let u_inv = upper_inverse(&self.u);
        let theta = u_inv * self.d;
        // The residual scatter, relative to the configured noise (1 when they agree).
        let dof = 3.0 * self.samples as f64 - 12.0;
        let ratio = if dof > 0.0 {
            (self.residual / dof).max(1.0)
        } else {
            1.0
        };
        // diag of (UᵀU)⁻¹ = U⁻¹ U⁻ᵀ: the squared row norms of U⁻¹.
        let var = Vector4::from_fn(|j, _| u_inv.row(j).norm_squared() * ratio);
        let mut k = Matrix3::zeros();
        let mut bias = Vector3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                k[(i, j)] = -theta[(j, i)] * self.scale[j];
            }
            bias[i] = theta[(3, i)] * self.scale[3];
        }
        let rel = self.config.prior_rel_std;
        let k_rel_std = [0, 1, 2].map(|j| rel * sqrt(var[j].min(1.0)));
        let rms = self.speed_squares / (self.samples.max(1) as f64);
        let x = rms.map(sqrt);
        // var(K_ij) = s_j² var_j; the rows' mean of |K̂ x|² is |K̂ x|²/3.
        let spread: f64 = (0..3)
            .map(|j| self.scale[j] * self.scale[j] * var[j] * rms[j])
            .sum();
        let size = (k * x).norm_squared() / 3.0;
        let rate_rel_std = if size > 0.0 { sqrt(spread / size) } else { 1.0 };
        let trusted =
            self.samples >= self.config.min_samples && rate_rel_std <= self.config.trust_rel_std;
        Identified {
            k,
            bias,
            k_rel_std,
            bias_std: self.scale[3] * sqrt(var[3].min(1.0)),
            rate_rel_std,
            noise_std: self.config.gyro_noise * sqrt(ratio),
            samples: self.samples,
            trusted,
        }
    }
}

/// sqrt(a² + b²) without overflow for the sizes met here (|a|, |b| < 1e150).
#[inline]
fn hypot(a: f64, b: f64) -> f64 {
    sqrt(a * a + b * b)
}

/// The inverse of an upper-triangular matrix with a positive diagonal (back substitution).
fn upper_inverse(u: &Matrix4<f64>) -> Matrix4<f64> {
    let mut inv = Matrix4::zeros();
    for c in 0..4 {
        for r in (0..=c).rev() {
            let mut acc = if r == c { 1.0 } else { 0.0 };
            for l in r + 1..=c {
                acc -= u[(r, l)] * inv[(l, c)];
            }
            inv[(r, c)] = acc / u[(r, r)];
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::Device;
    use crate::noise::Gaussian;

    fn speeds(t: f64) -> Vector3<f64> {
        Vector3::new(
            3000.0 * (40.0 * t).sin() + 500.0,
            200.0 * (70.0 * t).cos(),
            2.0 * (110.0 * t).sin() + 0.3,
        )
    }

    fn perturbed() -> Matrix3<f64> {
        let k = Device::paper_laptop().kinematics_matrix();
        Matrix3::from_fn(|i, j| k[(i, j)] * (1.0 + 0.03 * ((i * 3 + j) as f64 - 4.0) / 4.0))
    }

    #[test]
    fn recovers_a_perturbed_k_without_noise() {
        let nominal = Device::paper_laptop().kinematics_matrix();
        let truth = perturbed();
        let bias = Vector3::new(1e-3, -2e-3, 5e-4);
        let config = EstimatorConfig {
            gyro_noise: 1e-9,
            ..Default::default()
        };
        let mut est = KinematicsEstimator::new(&nominal, config).unwrap();
        // 50 ms at 1 kHz.
        for k in 0..50 {
            let s = speeds(k as f64 * 1e-3);
            assert!(est.update(&(-(truth * s) + bias), &s));
        }
        let id = est.estimate();
        let rel = (id.k - truth).norm() / truth.norm();
        assert!(rel < 1e-6, "relative K error {rel:e}");
        assert!((id.bias - bias).norm() < 1e-8);
        assert!(id.trusted, "{id:?}");
    }

    #[test]
    fn reports_a_confidence_that_covers_the_error_under_noise() {
        let nominal = Device::paper_laptop().kinematics_matrix();
        let truth = perturbed();
        let sigma = 3e-3;
        let mut noise = Gaussian::new(7);
        let config = EstimatorConfig {
            gyro_noise: sigma,
            ..Default::default()
        };
        let mut est = KinematicsEstimator::new(&nominal, config).unwrap();
        for k in 0..400 {
            let s = speeds(k as f64 * 1e-3);
            let e = Vector3::from_fn(|_, _| sigma * noise.sample());
            est.update(&(-(truth * s) + e), &s);
        }
        let id = est.estimate();
        for j in 0..3 {
            let err = (id.k.column(j) - truth.column(j)).amax() / nominal.column(j).norm();
            assert!(
                err < 4.0 * id.k_rel_std[j],
                "column {j}: error {err:e} vs 1 sigma {:e}",
                id.k_rel_std[j]
            );
        }
        // The residual scatter finds the noise level.
        assert!(
            (id.noise_std / sigma - 1.0).abs() < 0.15,
            "{}",
            id.noise_std
        );
    }

    #[test]
    fn an_unexcited_direction_keeps_its_prior() {
        let nominal = Device::paper_laptop().kinematics_matrix();
        let mut est = KinematicsEstimator::new(&nominal, EstimatorConfig::default()).unwrap();
        for k in 0..200 {
            let mut s = speeds(k as f64 * 1e-3);
            s[2] = 0.0; // the hinge never moves
            est.update(&-(nominal * s), &s);
        }
        let id = est.estimate();
        assert!(id.k_rel_std[2] > 0.9 * 0.2, "{:?}", id.k_rel_std);
        assert!(id.k_rel_std[0] < 1e-2);
    }

    /// Trust waits for the predicted rates to be known, and a noisier gyro than configured
    /// delays it (the residual scatter widens the covariance).
    #[test]
    fn trust_follows_the_predicted_rates() {
        let nominal = Device::paper_laptop().kinematics_matrix();
        let truth = perturbed();
        let run = |sigma: f64| {
            let mut noise = Gaussian::new(3);
            let mut est = KinematicsEstimator::new(&nominal, EstimatorConfig::default()).unwrap();
            for k in 0..20000 {
                let s = speeds(k as f64 * 1e-3) * 0.05;
                let e = Vector3::from_fn(|_, _| sigma * noise.sample());
                est.update(&(-(truth * s) + e), &s);
                if est.estimate().trusted {
                    return Some(k);
                }
            }
            None
        };
        let quiet = run(3e-3).expect("trusted with the configured noise");
        let loud = run(6e-3).expect("trusted with a noisier gyro");
        assert!(quiet >= 19 && loud > 3 * quiet, "{quiet} {loud}");
    }

    #[test]
    fn rejects_bad_input() {
        let nominal = Device::paper_laptop().kinematics_matrix();
        let bad = EstimatorConfig {
            gyro_noise: 0.0,
            ..Default::default()
        };
        assert!(KinematicsEstimator::new(&nominal, bad).is_err());
        assert!(KinematicsEstimator::new(&Matrix3::zeros(), EstimatorConfig::default()).is_err());
        let mut est = KinematicsEstimator::new(&nominal, EstimatorConfig::default()).unwrap();
        assert!(!est.update(&Vector3::new(f64::NAN, 0.0, 0.0), &Vector3::zeros()));
        assert_eq!(est.samples(), 0);
        assert!((est.estimate().k - nominal).norm() < 1e-14 * nominal.norm());
    }
}
