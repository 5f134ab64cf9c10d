//! SIGTERM and SIGINT become a flag that every loop checks: a stage finishes the frame in
//! hand, releases its ports (so no stale shared memory is left) and exits.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static TERMINATE: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    SIGNAL.store(sig, Ordering::SeqCst);
    TERMINATE.store(true, Ordering::SeqCst);
}

/// Installs the handlers (idempotent).
pub fn install() {
    for sig in [libc::SIGTERM, libc::SIGINT] {
        // SAFETY: the handler only stores into atomics, which is async-signal-safe.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as usize;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

pub fn terminated() -> bool {
    TERMINATE.load(Ordering::SeqCst)
}

/// The signal that asked for termination, 0 if none.
pub fn signal() -> i32 {
    SIGNAL.load(Ordering::SeqCst)
}

/// Asks the loops of this process to stop (as a signal would).
pub fn request_termination() {
    TERMINATE.store(true, Ordering::SeqCst);
}
