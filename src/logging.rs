//! The log of every teleop process (the command, the supervisor, its roles and a site's link):
//! the libraries' `tracing` events and zenoh's, on stderr, filtered by `-v` or `RUST_LOG`
//! (docs/running.md, "Logs"). What a command prints as its result (tables, `error: ...`, the
//! one `--rt` line) is not a log and is printed whatever the level.

use std::io::{IsTerminal, Write};

use tracing_subscriber::EnvFilter;

/// zenoh's part of the default filter: its errors, and the TLS link's warnings, since a refused
/// handshake (a peer with the wrong certificate) is seen only by the listening site's zenoh,
/// which logs it; not its other warnings (one per connect retry). `RUST_LOG` overrides.
const ZENOH: &str = "zenoh=error,zenoh_link_tls::unicast=warn";

/// The filter of a process run with `-v` given `verbose` times: `RUST_LOG` if set, else warnings
/// (info with `-v`, debug with `-vv`, trace beyond), zenoh as `ZENOH` says.
pub fn filter(verbose: u8) -> String {
    filter_of(std::env::var("RUST_LOG").ok().as_deref(), verbose)
}

fn filter_of(rust_log: Option<&str>, verbose: u8) -> String {
    match rust_log {
        Some(filter) if !filter.trim().is_empty() => filter.to_string(),
        _ => {
            let level = match verbose {
                0 => "warn",
                1 => "info",
                2 => "debug",
                _ => "trace",
            };
            format!("{level},{ZENOH}")
        }
    }
}

/// Sends this process's events that `filter` lets through to stderr, in colour on a terminal.
/// Called once, first thing in `main`.
pub fn init(filter: &str) {
    let terminal = std::io::stderr().is_terminal();
    // Set once per process: nothing else installs a subscriber, so this cannot fail.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(EnvFilter::builder().parse_lossy(filter))
        .with_writer(move || Line { terminal })
        .with_ansi(terminal)
        .try_init();
}

/// stderr for one event. On a terminal it first clears the line, so that an event never lands
/// after a progress bar (which is drawn again below it).
struct Line {
    terminal: bool,
}

impl Write for Line {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut stderr = std::io::stderr().lock();
        if std::mem::take(&mut self.terminal) {
            stderr.write_all(b"\r\x1b[2K")?;
        }
        stderr.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_v_opens_a_level_and_zenoh_keeps_its_own() {
        assert_eq!(filter_of(None, 0), format!("warn,{ZENOH}"));
        assert_eq!(filter_of(None, 1), format!("info,{ZENOH}"));
        assert_eq!(filter_of(Some(""), 2), format!("debug,{ZENOH}"));
        assert_eq!(filter_of(None, 9), format!("trace,{ZENOH}"));
        for verbose in 0..4 {
            assert!(EnvFilter::builder().parse(filter_of(None, verbose)).is_ok());
        }
    }

    #[test]
    fn rust_log_overrides_the_flags() {
        assert_eq!(
            filter_of(Some("teleop_supervisor=debug"), 0),
            "teleop_supervisor=debug"
        );
        assert_eq!(filter_of(Some("error"), 2), "error");
    }
}
