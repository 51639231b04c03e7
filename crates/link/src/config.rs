//! The one zenoh session configuration of the project: peer mode between two explicit
//! endpoints, no scouting, and a runtime of one worker (zenoh's thread hand-offs cost more than
//! the wire on a 2-core machine: an early measurement here gave 316 µs round trip with the default
//! runtime and 123 µs with this one; docs/benchmarks.md, "The network hop", has a later check).

use anyhow::{Context, Result, anyhow};

pub use super::credentials::Credentials;

/// zenoh's runtime, every pool handed over to one `app` worker. Read by zenoh from the
/// environment the first time a session opens, so a process is started with it (`use_one_worker`).
pub const ONE_WORKER_RUNTIME: &str = "(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), net: (handover: app))";

/// Where this end of the link is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Wait for the peer at this locator.
    Listen(String),
    /// Reach the peer at this locator, retrying until it answers or `wait_s` has passed.
    Connect(String),
}

impl Endpoint {
    /// The locator, e.g. `tcp/10.0.0.1:7447`.
    pub fn locator(&self) -> &str {
        match self {
            Endpoint::Listen(l) | Endpoint::Connect(l) => l,
        }
    }
}

/// Checks that `locator` is a zenoh endpoint of a protocol this build has: `tcp/HOST:PORT`,
/// `udp/HOST:PORT` or `tls/HOST:PORT`.
pub fn parse_locator(locator: &str) -> Result<String, String> {
    let endpoint: zenoh::config::EndPoint = locator
        .parse()
        .map_err(|e| format!("`{locator}` is not a zenoh endpoint (PROTO/HOST:PORT): {e}"))?;
    let proto = endpoint.protocol();
    match proto.as_str() {
        "tcp" | "udp" | "tls" => {}
        other => {
            return Err(format!(
                "`{locator}`: protocol `{other}` is not built in (tcp, udp or tls)"
            ));
        }
    }
    let address = endpoint.address();
    let address = address.as_str();
    let port = address
        .rsplit_once(':')
        .and_then(|(_, p)| p.parse::<u16>().ok());
    if port.is_none() {
        return Err(format!("`{locator}`: `{address}` has no port (HOST:PORT)"));
    }
    Ok(locator.to_string())
}

/// Makes this process run under `ONE_WORKER_RUNTIME` unless the user chose a `ZENOH_RUNTIME`:
/// zenoh reads it from the environment only, so the process executes itself again with it set
/// (same pid, arguments, scheduling and parent-death signal) rather than change its own
/// environment while other code may read it. Call it first thing in a process that opens a
/// session; it returns only if the variable is set already, or with the error of the `exec`.
pub fn use_one_worker() -> Result<()> {
    use std::os::unix::process::CommandExt;
    if std::env::var_os("ZENOH_RUNTIME").is_some() {
        return Ok(());
    }
    let exe = std::env::current_exe().context("finding this executable to set ZENOH_RUNTIME")?;
    let error = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env("ZENOH_RUNTIME", ONE_WORKER_RUNTIME)
        .exec();
    Err(error).context("executing this program again with ZENOH_RUNTIME set")
}

/// The session configuration of one link end at `endpoint`; `wait_s` bounds a connecting end's
/// retries.
pub fn session_config(
    endpoint: &Endpoint,
    wait_s: f64,
    credentials: Option<&Credentials>,
) -> Result<zenoh::Config> {
    let mut config = zenoh::Config::default();
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow!("zenoh config `{key}` = {value}: {e}"))
    };
    set("mode", "\"peer\"".into())?;
    set("scouting/multicast/enabled", "false".into())?;
    set("scouting/gossip/enabled", "false".into())?;
    // zenoh's low-latency transport: each message written on the caller's thread, no batching
    // task between. The bilateral hop's p50 fell from 74–79 µs to 52–54 µs on loopback (`teleop
    // bench`, docs/benchmarks.md), the link's CPU did not grow. It needs QoS off (one flow here,
    // so priorities had nothing to order) and messages within one batch (frames are < 300 B).
    // Not over TLS: there zenoh 1.10's low-latency transport lost frames (a lockstep pair hung
    // on a missing sample, 11 of 4 000 lost), where its default transport lost none.
    if !endpoint.locator().starts_with("tls/") {
        set("transport/unicast/qos/enabled", "false".into())?;
        set("transport/unicast/lowlatency", "true".into())?;
        // Its receiver takes a fresh zeroed buffer of one batch for every message while the
        // last one is still held by the subscriber's queue: 64 KiB by default (a memset and page
        // faults per sample in the link's profile), 2 KiB here, for frames of at most 512 bytes.
        set("transport/link/tx/batch_size", "2048".into())?;
    }
    let locator = serde_json::to_string(endpoint.locator())?;
    match endpoint {
        Endpoint::Listen(_) => {
            set("listen/endpoints", format!("[{locator}]"))?;
            set("connect/endpoints", "[]".into())?;
            // A port in use is an error at once, not a retry.
            set("listen/timeout_ms", "0".into())?;
            set("listen/exit_on_failure", "true".into())?;
        }
        Endpoint::Connect(_) => {
            set("listen/endpoints", "[]".into())?;
            set("connect/endpoints", format!("[{locator}]"))?;
            set(
                "connect/timeout_ms",
                format!("{}", (wait_s * 1000.0) as i64),
            )?;
            set("connect/exit_on_failure", "true".into())?;
            // Soon after the peer starts listening, not seconds after. One object:
            // `connect/retry` is absent from the default config, so its fields cannot be set
            // one by one (zenoh: "unknown key").
            set(
                "connect/retry",
                "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 1.5}".into(),
            )?;
        }
    }
    if let Some(c) = credentials {
        let path = |p: &std::path::Path| -> Result<String> {
            let p = p
                .canonicalize()
                .with_context(|| format!("reading the credential {}", p.display()))?;
            Ok(serde_json::to_string(&p.to_string_lossy())?)
        };
        let (ca, cert, key) = (path(&c.ca)?, path(&c.cert)?, path(&c.key)?);
        set("transport/link/tls/root_ca_certificate", ca)?;
        set("transport/link/tls/enable_mtls", "true".into())?;
        set("transport/link/tls/listen_certificate", cert.clone())?;
        set("transport/link/tls/listen_private_key", key.clone())?;
        set("transport/link/tls/connect_certificate", cert)?;
        set("transport/link/tls/connect_private_key", key)?;
        // The sites are named by address in the tests; what is checked is the CA's signature.
        set("transport/link/tls/verify_name_on_connect", "false".into())?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locators_are_checked() {
        assert!(parse_locator("tcp/127.0.0.1:7447").is_ok());
        assert!(parse_locator("udp/10.1.2.3:9000").is_ok());
        assert!(parse_locator("tls/10.1.2.3:9000").is_ok());
        assert!(parse_locator("127.0.0.1:7447").is_err());
        assert!(parse_locator("quic/127.0.0.1:7447").is_err());
        assert!(parse_locator("tcp/127.0.0.1").is_err());
    }

    #[test]
    fn both_kinds_of_end_make_a_config() {
        for e in [
            Endpoint::Listen("tcp/127.0.0.1:7447".into()),
            Endpoint::Connect("udp/127.0.0.1:7447".into()),
        ] {
            session_config(&e, 30.0, None).unwrap();
        }
    }
}
