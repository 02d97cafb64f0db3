//! Stopping a run cleanly on SIGINT (Ctrl-C) or SIGTERM (a scheduler's stop).
//!
//! Contract: [`install`] (called once by the `valvetol` binary, before any work) takes
//! over SIGINT and SIGTERM — also where the shell started valvetol with SIGINT ignored,
//! as it does for a background job (`valvetol run … &`): installing a handler replaces
//! the inherited "ignore". Outside a [`Graceful`] section a signal ends the process as
//! its default action would. Inside one (a run writing into its output folder) the first
//! signal is only recorded and announced: the run polls [`requested`] between chunks of
//! variants and between the files it writes, stops at the next such point with an
//! [`Interrupted`] error, keeps every finished chunk in `DIR/partial/`, and the command
//! line prints how to resume and exits 128 + the signal number (130 for SIGINT, 143 for
//! SIGTERM). A second signal ends the process at once (the default action): every file
//! valvetol writes is written to a temporary name and renamed, so even then nothing half
//! written looks finished, and `--resume` cleans the temporaries up.
//!
//! A library user that never calls [`install`] never sees [`requested`] return a signal.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// The signal received inside a graceful section (0: none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);
/// Whether a graceful section is open.
static GRACEFUL: AtomicBool = AtomicBool::new(false);

/// A stop asked for by a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("interrupted by {}", signal_name(self.signal))]
pub struct Interrupted {
    /// The signal number (2 SIGINT, 15 SIGTERM).
    pub signal: i32,
}

impl Interrupted {
    /// The exit code of a process stopped by this signal, as shells report it: 128 + the
    /// signal number.
    pub fn exit_code(&self) -> i32 {
        128 + self.signal
    }
}

/// `SIGINT`, `SIGTERM` or `signal N`.
pub fn signal_name(signal: i32) -> String {
    match signal {
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// Takes over SIGINT and SIGTERM (see the module contract). Call once, before any other
/// thread starts work.
///
/// # Errors
/// The handlers cannot be installed (the process then keeps the default actions).
#[cfg(unix)]
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::Builder::new()
        .name("valvetol-signals".into())
        .spawn(move || {
            for signal in signals.forever() {
                let first = RECEIVED.load(Ordering::SeqCst) == 0;
                if !GRACEFUL.load(Ordering::SeqCst) || !first {
                    // Outside a run, or a second signal: what the signal does by default.
                    signal_hook::low_level::emulate_default_handler(signal).ok();
                    std::process::exit(128 + signal);
                }
                RECEIVED.store(signal, Ordering::SeqCst);
                eprintln!(
                    "\n{}: stopping after the work in flight; the finished variants are kept ({} again to stop at once)",
                    signal_name(signal),
                    signal_name(signal)
                );
            }
        })?;
    Ok(())
}

/// Off Unix there are no signals to take over.
#[cfg(not(unix))]
pub fn install() -> std::io::Result<()> {
    Ok(())
}

/// While alive, a signal asks the run to stop instead of ending the process.
#[derive(Debug)]
pub struct Graceful(());

impl Graceful {
    /// Opens a graceful section.
    pub fn enter() -> Graceful {
        GRACEFUL.store(true, Ordering::SeqCst);
        Graceful(())
    }
}

impl Drop for Graceful {
    fn drop(&mut self) {
        GRACEFUL.store(false, Ordering::SeqCst);
    }
}

/// The stop asked for, if a signal arrived inside a graceful section.
pub fn requested() -> Option<Interrupted> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        signal => Some(Interrupted { signal }),
    }
}

/// `Err` when a stop was asked for: for the points at which a run may stop.
///
/// # Errors
/// [`Interrupted`] once a signal arrived inside a graceful section.
pub fn check() -> Result<(), Interrupted> {
    requested().map_or(Ok(()), Err)
}
