//! Ctrl-C and SIGTERM for a command-line tool: the first signal sets a flag the command
//! checks (it then stops and leaves its output folder as it was, [`crate::output`]); a
//! second one stops at once, except while a commit renames files into place.
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

static INTERRUPTED: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();

extern "C" fn on_interrupt(sig: libc::c_int) {
    crate::output::note_interrupt();
    if let Some(f) = INTERRUPTED.get() {
        // Second signal: stop now — unless the outputs are being renamed into place (a
        // few renames; stopping there would leave a folder of old and new files).
        if f.swap(true, std::sync::atomic::Ordering::SeqCst) && !crate::output::committing() {
            unsafe { libc::_exit(128 + sig) };
        }
        // write(2) is async-signal-safe (eprintln! is not): say why the run stops.
        let msg: &[u8] = if sig == libc::SIGTERM {
            b"\ncarvib: SIGTERM received: stopping cleanly (a second signal stops at once)\n"
        } else {
            b"\ncarvib: interrupted: stopping cleanly (a second Ctrl-C stops at once)\n"
        };
        unsafe { libc::write(2, msg.as_ptr().cast(), msg.len()) };
    }
}

/// Behave like a Unix tool when the output pipe closes (`carvib modes ... | head`): end
/// quietly on SIGPIPE instead of panicking on the failed write.
pub fn default_sigpipe() {
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// SIGINT (Ctrl-C) and SIGTERM (what Slurm and Kubernetes send at a time limit or a
/// preemption) set `flag`: the run stops at its next check, like a Ctrl-C.
pub fn install(flag: Arc<AtomicBool>) {
    let _ = INTERRUPTED.set(flag);
    #[cfg(unix)]
    for sig in [libc::SIGINT, libc::SIGTERM] {
        unsafe {
            libc::signal(
                sig,
                on_interrupt as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
    }
}
