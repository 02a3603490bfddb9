//! SIGINT and SIGTERM as a request to stop: the node then leaves the DDS network cleanly
//! (its participant announces that it is gone) instead of vanishing, which would leave
//! peers believing in it until its lease runs out. Written with `libc` directly: one flag,
//! set by a handler that does nothing else (all a signal handler may safely do).

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

#[cfg(unix)]
extern "C" fn request_stop(_signal: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Installs the handlers; call once, before other threads start.
pub fn install() {
    #[cfg(unix)]
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe; it is
    // installed from the main thread before any other thread exists.
    unsafe {
        let handler = request_stop as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// Whether SIGINT or SIGTERM has arrived.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
