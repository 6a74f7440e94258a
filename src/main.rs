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
    match cli::run() {
        Ok(code) => code,
        Err(e) => {
            // The cause chain on one line; a cause that its parent's message
            // already ends with (an error that prints its source) is not repeated.
            let mut line = String::new();
            let mut parent = String::new();
            for cause in e.chain() {
                let text = cause.to_string();
                let repeated = parent.ends_with(&text);
                parent = text.clone();
                if repeated {
                    continue;
                }
                if !line.is_empty() {
                    line.push_str(": ");
                }
                line.push_str(&text);
            }
            eprintln!("error: {line}");
            ExitCode::from(2)
        }
    }
}
