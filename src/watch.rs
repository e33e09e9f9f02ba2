//! Progress and cancellation of long parallel work (the Monte Carlo's runs, the atlas's
//! cells): a [`Watch`] shared between the threads that work and one that watches.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Items finished so far, and whether the watcher asked to stop.
#[derive(Debug, Default)]
pub struct Watch {
    done: AtomicUsize,
    cancel: AtomicBool,
}

impl Watch {
    /// Items finished so far.
    pub fn done(&self) -> usize {
        self.done.load(Ordering::Relaxed)
    }

    /// Start no further item.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether [`Watch::cancel`] was called.
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Count one more item finished.
    pub(crate) fn finished_one(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }
}
