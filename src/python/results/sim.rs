//! The closed loop's results: `Simulation` (`simulate`), its `SimulationSummary` and, for
//! the adaptive loop, the `Identification` it made in flight.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{item, Array, Pair, ResultClass};

type Row3 = [f64; 3];

result_class! {
    /// A closed-loop run (`flatfall.simulate`): numpy arrays, one row per sample of the
    /// controller (rad, rad/s, s), and the run's summary.
    struct SimulationResult as "Simulation" {
        /// Sample times (s), shape (N,).
        t: Array,
        /// Plant posture (ψ, θ, φ, θ3), shape (N, 4).
        posture: Array,
        /// Delivered rotor speeds (θ̇1, θ̇2, θ̇3), shape (N, 3).
        rotor_speeds: Array,
        /// Commanded rotor speeds, shape (N, 3).
        commands: Array,
        /// Flat-output error y − y_ref, shape (N, 3).
        flat_error: Array,
        /// Angular momentum H of the plant's device, shape (N, 3).
        momentum: Array,
        /// H of the controller's device on the plant's motion (mismatch), shape (N, 3).
        model_momentum: Array,
        /// The run's figures.
        summary: Py<SimulationSummary>,
    }
}

impl ResultClass for SimulationResult {
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.fields(py)?;
        d.set_item("summary", self.summary.get().dict(py)?)?;
        Ok(d)
    }

    fn repr(&self, py: Python<'_>) -> PyResult<String> {
        let s = self.summary.get();
        Ok(format!(
            "Simulation(n={}, {}, {}, {}, {})",
            self.t.bind(py).as_any().len()?,
            item(py, "controller", &s.controller)?,
            item(py, "t_end", s.t_end)?,
            item(py, "final_error", s.final_error)?,
            item(py, "stopped", &s.stopped)?
        ))
    }
}

result_class! {
    /// The figures of a closed-loop run (`Simulation.summary`; rad, rad/s, s).
    struct SimulationSummary as "SimulationSummary" {
        /// The controller flown: "pd", "replan" or "adaptive".
        controller: String,
        /// Final time reached (s).
        t_end: f64,
        /// Last posture minus the maneuver's end posture (ψ wrapped to (−π, π]).
        final_error: (f64, f64, f64, f64),
        /// Flat-output error at `t_end`.
        final_flat_error: Row3,
        /// max |delivered speed| per actuator (rad/s).
        peak_speeds: Row3,
        /// (min, max) of θ3.
        theta3_range: Pair,
        /// Whether θ3 stayed within the plan's θ3 limits.
        theta3_within_limits: bool,
        /// Time with the commands scaled by the saturation policy (s).
        time_saturated: f64,
        /// Samples at which the λ3 policy acted.
        lambda3_events: usize,
        /// max ‖H‖/‖A ω0‖ with the plant's device.
        peak_momentum: f64,
        /// max ‖H‖/‖A ω0‖ with the controller's device on the plant's motion.
        peak_model_momentum: f64,
        /// Successful replans.
        replans: usize,
        /// Times of the successful replans (s).
        replan_times: Vec<f64>,
        /// Wall-clock seconds of each successful replan.
        replan_solve_seconds: Vec<f64>,
        /// Failed replans: (time, reason).
        replan_failures: Vec<(f64, String)>,
        /// Replans planned but not flown (the adaptive loop's growth test): (time, reason).
        replan_rejections: Vec<(f64, String)>,
        /// What the adaptive loop identified (None for the other loops).
        identification: Option<Py<Identification>>,
        /// (time, reason) of a run that stopped early (with `partial=True`), else None.
        stopped: Option<(f64, String)>,
    }
}

impl ResultClass for SimulationSummary {
    /// The attributes, with those of `identification` in its place (absent when None).
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (key, value) in self.fields(py)?.iter() {
            if key.extract::<&str>()? == "identification" {
                if let Some(id) = &self.identification {
                    for (k, v) in id.get().dict(py)?.iter() {
                        d.set_item(k, v)?;
                    }
                }
            } else {
                d.set_item(key, value)?;
            }
        }
        Ok(d)
    }

    fn repr(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "SimulationSummary({}, {}, {}, {}, {}, {})",
            item(py, "controller", &self.controller)?,
            item(py, "t_end", self.t_end)?,
            item(py, "final_error", self.final_error)?,
            item(py, "peak_speeds", self.peak_speeds)?,
            item(py, "replans", self.replans)?,
            item(py, "stopped", &self.stopped)?
        ))
    }
}

result_class! {
    /// What the adaptive loop identified in flight (`SimulationSummary.identification`).
    struct Identification as "Identification" {
        /// The identified K = A⁻¹B (rows).
        identified_k: [Row3; 3],
        /// The plant's K (rows).
        true_k: [Row3; 3],
        /// |K_identified − K| / |K| at the end.
        k_error: f64,
        /// 1σ of each column of K's entries, relative to the nominal column's size.
        k_rel_std: Row3,
        /// 1σ of the body rates K predicts, relative to their size.
        rate_rel_std: f64,
        /// When the identification was first trusted (s), or None.
        trusted_at: Option<f64>,
        /// The gyro bias estimate (rad/s).
        gyro_bias_estimate: Row3,
        /// 1σ of each bias component (rad/s).
        gyro_bias_std: f64,
        /// The identified actuator time constants (s).
        time_constants: Row3,
        /// The plant's actuator time constants (s).
        true_time_constants: Row3,
    }
}

impl ResultClass for Identification {
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.fields(py)
    }

    fn repr(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Identification({}, {}, {})",
            item(py, "k_error", self.k_error)?,
            item(py, "trusted_at", self.trusted_at)?,
            item(py, "time_constants", self.time_constants)?
        ))
    }
}
