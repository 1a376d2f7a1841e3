//! SIGINT and SIGTERM stop a render cleanly: the first one raises the run's cancel token
//! (the pipeline stops at the next tile, keeps every finished frame and writes a report
//! that says it was interrupted), and the process exits 130 or 143 as shells and farm
//! managers expect (128 + the signal number). A second SIGINT while stopping exits at once.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use jobs::CancelToken;
use signal_hook::consts::{SIGINT, SIGTERM};

pub(crate) struct StopSignals {
    token: CancelToken,
    int: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

impl StopSignals {
    pub(crate) fn install() -> std::io::Result<StopSignals> {
        let token = CancelToken::new();
        let (int, term) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
        // A second Ctrl-C while the first is being honoured exits at once (order matters:
        // the conditional shutdown is registered before the flag it looks at is raised).
        signal_hook::flag::register_conditional_shutdown(SIGINT, 130, Arc::clone(token.flag()))?;
        for (signal, which) in [(SIGINT, &int), (SIGTERM, &term)] {
            signal_hook::flag::register(signal, Arc::clone(which))?;
            signal_hook::flag::register(signal, Arc::clone(token.flag()))?;
        }
        Ok(StopSignals { token, int, term })
    }

    pub(crate) fn token(&self) -> CancelToken {
        self.token.clone()
    }

    /// The signal that stopped the run, if one did.
    pub(crate) fn received(&self) -> Option<&'static str> {
        if self.term.load(Ordering::SeqCst) {
            Some("SIGTERM")
        } else if self.int.load(Ordering::SeqCst) {
            Some("SIGINT")
        } else {
            None
        }
    }

    /// 143 after SIGTERM, 130 after SIGINT (or any other stop).
    pub(crate) fn exit_code(&self) -> u8 {
        if self.term.load(Ordering::SeqCst) { 143 } else { 130 }
    }
}
