//! The operator's Stop as every run sees it: a latch, not a flag. STOP (the button, Esc, the
//! close dialog, a lost link) raises it; a run holds the [`RunStop`] taken at its explicit
//! Start and counts as stopped once any STOP came after that moment. Nothing lowers it: the
//! only way past a STOP is the next explicit Start, which takes a new `RunStop`.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// The Stop button's latch, shared by the window and the thread that drives the robot.
#[derive(Debug, Clone, Default)]
pub struct StopLatch {
    /// How many times STOP was raised: only ever counts up.
    raised: Arc<AtomicU64>,
}

impl StopLatch {
    pub fn new() -> Self {
        StopLatch::default()
    }

    /// STOP: every run started before this moment stops, running or still queued.
    pub fn raise(&self) {
        self.raised.fetch_add(1, Ordering::SeqCst);
    }

    /// What a run started now watches: it is stopped by any STOP raised from now on.
    pub fn start_run(&self) -> RunStop {
        RunStop {
            latch: self.clone(),
            started_after: self.raised.load(Ordering::SeqCst),
        }
    }
}

/// The Stop as one run sees it: raised for good once a STOP came after the run's Start.
#[derive(Debug, Clone)]
pub struct RunStop {
    latch: StopLatch,
    /// The latch's count at the run's Start.
    started_after: u64,
}

impl RunStop {
    /// Whether STOP was raised since this run's Start (it stays raised).
    pub fn is_raised(&self) -> bool {
        self.latch.raised.load(Ordering::SeqCst) != self.started_after
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_stays_raised_for_the_run_and_a_new_start_is_not_stopped() {
        let latch = StopLatch::new();
        let first = latch.start_run();
        assert!(!first.is_raised());
        latch.raise();
        assert!(first.is_raised());
        // Taking a new run's view does not lower the old one's.
        let second = latch.start_run();
        assert!(first.is_raised());
        assert!(!second.is_raised());
        latch.raise();
        assert!(second.is_raised());
    }
}
