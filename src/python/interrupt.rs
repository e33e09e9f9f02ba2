//! Long calls a user can watch and stop. The work runs on a thread of its own, without the
//! interpreter; the calling thread waits for it in slices of [`POLL`], and between slices
//! re-attaches, checks for Ctrl-C (`Python::check_signals`, which raises `KeyboardInterrupt`)
//! and calls the progress hook. A call that finishes within the first slice returns as soon
//! as it is done.
//!
//! On an interrupt (or an error of the progress hook) the call raises at once. Cooperative
//! work (the Monte Carlo runs) is told to stop and given up to [`GRACE`] to do so; other work
//! (one plan, one simulation: bounded by their iteration and sample limits) finishes in the
//! background and its result is dropped.

use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

use pyo3::prelude::*;

use super::errors::{catch_panic, internal_error};

/// How long the work runs between two checks for Ctrl-C and two progress reports.
pub(crate) const POLL: Duration = Duration::from_millis(50);

/// How long cooperative work may take to stop once it is told to: a Monte Carlo run ends
/// within it; an atlas cell or a sizing's plan may run longer (a refused cell's analyses take
/// seconds), and finishes in the background, its result dropped, while the call has raised.
pub(crate) const GRACE: Duration = Duration::from_millis(100);

/// Run `work` on its own thread; every [`POLL`] check for Ctrl-C and call `tick`. On an
/// interrupt, or an error from `tick`, call `cancel` (if given, then wait up to [`GRACE`] for
/// the work to stop) and raise. A panic in `work` is an internal error of `what`.
pub(crate) fn run<T, W, K>(
    py: Python<'_>,
    what: &str,
    work: W,
    mut tick: K,
    cancel: Option<&dyn Fn()>,
) -> PyResult<T>
where
    T: Send + 'static,
    W: FnOnce() -> T + Send + 'static,
    K: FnMut(Python<'_>) -> PyResult<()>,
{
    let (tx, rx) = mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name(format!("flatfall-{what}"))
        .spawn(move || {
            // The receiver is gone when the caller was interrupted: nothing to do then.
            let _ = tx.send(catch_panic(work));
        })
        .map_err(|e| internal_error(what, &format!("cannot start a thread: {e}")))?;
    let mut rx = rx;
    loop {
        let (got, back) = py.detach(move || (rx.recv_timeout(POLL), rx));
        rx = back;
        match got {
            Ok(result) => return result.map_err(|m| internal_error(what, &m)),
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = py.check_signals().and_then(|()| tick(py)) {
                    if let Some(stop) = cancel {
                        stop();
                        let _ = py.detach(move || rx.recv_timeout(GRACE));
                    }
                    return Err(e);
                }
            }
            Err(RecvTimeoutError::Disconnected) => {
                return Err(internal_error(
                    what,
                    "the worker thread ended without a result",
                ))
            }
        }
    }
}
