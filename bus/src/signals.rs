//! SIGTERM and SIGINT become a flag that every loop checks: a stage finishes the frame in
//! hand, releases its ports (so no stale shared memory is left) and exits.
//!
//! SIGUSR1 is the supervisor telling a producer that one of its consumers died: a send
//! waiting on a full consumer then gives up on it (what it held is replayed to the
//! restarted consumer from the producer's replay ring).

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static TERMINATE: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);
static CONSUMER_LOST: AtomicBool = AtomicBool::new(false);

extern "C" fn on_consumer_lost(_: libc::c_int) {
    CONSUMER_LOST.store(true, Ordering::SeqCst);
}

extern "C" fn on_signal(sig: libc::c_int) {
    SIGNAL.store(sig, Ordering::SeqCst);
    TERMINATE.store(true, Ordering::SeqCst);
}

/// Installs the handlers (idempotent).
pub fn install() {
    // SIGUSR1 restarts interrupted calls: it must not fail a send or a wait half-way (the
    // waiting send polls its flag between retries anyway).
    let handlers = [
        (libc::SIGTERM, on_signal as *const () as usize, 0),
        (libc::SIGINT, on_signal as *const () as usize, 0),
        (libc::SIGUSR1, on_consumer_lost as *const () as usize, libc::SA_RESTART),
    ];
    for (sig, handler, flags) in handlers {
        // SAFETY: the handlers only store into atomics, which is async-signal-safe.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = handler;
            action.sa_flags = flags;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

/// A consumer was lost since the flag was last cleared.
pub fn consumer_lost() -> bool {
    CONSUMER_LOST.load(Ordering::SeqCst)
}

pub fn clear_consumer_lost() {
    CONSUMER_LOST.store(false, Ordering::SeqCst);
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

/// Takes back a termination request (a drill that stopped one flight goes on to the next).
pub fn clear_termination() {
    TERMINATE.store(false, Ordering::SeqCst);
    SIGNAL.store(0, Ordering::SeqCst);
}
