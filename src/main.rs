//! The `uh1h-fit` command line.  Each subcommand is one file in `cli/`; errors are
//! reported once here, as a one-line cause chain, with a non-zero exit.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    // Piping into `head` should end the program quietly, as for any Unix tool,
    // not as a panic on a broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Keep freed memory for reuse.  A fit allocates and frees sensitivity
    // matrices of a few MB per maneuver many times over; by default glibc hands
    // them back to the kernel (unmapping them, or trimming its threads' arenas),
    // which gives zeroed pages on the next allocation.  Measured (perf) on the
    // default fit: the kernel's page clearing took a third of its CPU time with
    // a build running beside it, and the fit's wall time falls by about 5 % on
    // an idle machine; with these settings the kernel's share is 1.5 %.
    // Allocations up to 32 MB come from the heap, and the heap is trimmed only
    // beyond 1 GB of free memory at its top.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt before any thread starts; it only sets two tunables.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
    // The commands that poll for SIGINT and SIGTERM install their handler
    // (`cli::run`); after one, the process exits as if killed by it.
    match cli::run() {
        // A command that finished its files after a signal arrived still reports
        // the signal (what it wrote is complete).
        Ok(code) => match uh1h_fit::interrupt::requested() {
            Some(signal) => ExitCode::from(uh1h_fit::interrupt::Interrupted { signal }.exit_code()),
            None => code,
        },
        Err(e) => {
            // Whatever failed after a signal arrived failed because of it.
            if let Some(signal) = uh1h_fit::interrupt::requested() {
                let i = uh1h_fit::interrupt::Interrupted { signal };
                eprintln!("uh1h-fit: {i}");
                return ExitCode::from(i.exit_code());
            }
            // The cause chain on one line; every library error prints only its own
            // message and keeps its cause as a source, so each cause appears once.
            let line: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            let line = line.join(": ");
            eprintln!("error: {line}");
            ExitCode::from(2)
        }
    }
}
