//! Interrupts: SIGINT (Ctrl-C) and SIGTERM (a scheduler's preemption or time
//! limit) ask the program to stop at its next safe point, so that it leaves
//! nothing behind but what was complete before it started.
//!
//! [`install`] replaces the default dispositions (which kill the process where
//! it stands, mid-write, with temporary files on disk) with a handler that only
//! records the signal.  Long work polls [`requested`] between its steps (the
//! fit between iterations, the batch between jobs, `synth` between maneuvers)
//! and returns [`Interrupted`]; the files it had open are removed as their
//! guards drop, and the CLI exits with 128 + the signal's number, as a shell
//! reports a process killed by it.  A second signal of the same kind, while
//! the first is being honoured, ends the process at once.

use std::sync::atomic::{AtomicI32, Ordering};

static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    // Only async-signal-safe work here: an atomic store, and on a repeat the
    // default disposition restored and the signal raised again.
    if SIGNAL.swap(sig, Ordering::SeqCst) == sig {
        // SAFETY: signal and raise are async-signal-safe.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
    }
}

/// Route SIGINT and SIGTERM to the flag.  Call once, early in `main`.
pub fn install() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction with a handler of the right signature and an
        // empty mask; SA_RESTART keeps interrupted reads and writes going.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            action.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

/// SIGINT's number, for [`request`].
pub const SIGINT: i32 = libc::SIGINT;

/// Ask the work in progress to stop at its next safe point, as if `signal`
/// had been received: for a host that keeps its own signal handlers (the
/// Python package, which sees Ctrl-C as Python's KeyboardInterrupt).
pub fn request(signal: i32) {
    SIGNAL.store(signal, Ordering::SeqCst);
}

/// Forget a received signal or [`request`], once the work it stopped has
/// returned (a host that goes on running calls this before its next call).
pub fn clear() {
    SIGNAL.store(0, Ordering::SeqCst);
}

/// The signal received, if any (its number).
pub fn requested() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// `Err(Interrupted)` once a signal has been received.
pub fn check() -> Result<(), Interrupted> {
    requested().map_or(Ok(()), |signal| Err(Interrupted { signal }))
}

/// Work stopped by a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("interrupted by {}: stopped, and nothing unfinished was kept", signal_name(*.signal))]
pub struct Interrupted {
    pub signal: i32,
}

impl Interrupted {
    /// The exit code a shell gives a process killed by the signal.
    pub fn exit_code(&self) -> u8 {
        (128 + self.signal).clamp(0, 255) as u8
    }
}

/// SIGINT or SIGTERM by name.
pub fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}
