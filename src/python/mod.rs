//! Python bindings: the extension module `flatfall._core`, re-exported by the pure-Python
//! package `flatfall` (python/flatfall/__init__.py).
//!
//! Layout: one file per area, each with a `register` function called from the module
//! initialiser below. `errors` holds the exception hierarchy (and `From<flatfall::Error> for
//! PyErr`), `arrays` the argument readers and numpy output helpers shared by all areas,
//! `results` the typed result classes, `interrupt` the runner of long calls (Ctrl-C and progress while the work runs on a thread of
//! its own).
//! The bindings stay thin: validation of shapes and types here, everything else in the core.

use pyo3::prelude::*;

pub(crate) mod arrays;
pub(crate) mod atlas;
pub(crate) mod device;
pub(crate) mod errors;
pub(crate) mod interrupt;
pub(crate) mod montecarlo;
pub(crate) mod plan;
pub(crate) mod results;
pub(crate) mod sim;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The bounds (rad) beyond which an angle looks like degrees (see `units`).
    m.add("PSI_BOUND", crate::units::PSI_BOUND)?;
    m.add("POSTURE_BOUND", crate::units::POSTURE_BOUND)?;
    m.add("HINGE_LIMIT_BOUND", crate::units::HINGE_LIMIT_BOUND)?;
    m.add("EULER_MARGIN_BOUND", crate::units::EULER_MARGIN_BOUND)?;
    errors::register(m)?;
    device::register(m)?;
    results::register(m)?;
    plan::register(m)?;
    sim::register(m)?;
    montecarlo::register(m)?;
    atlas::register(m)?;
    Ok(())
}
