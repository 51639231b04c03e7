//! The link's mutual TLS over loopback: credentials made with `HOW_TO_MAKE`'s own commands carry a
//! put between two sessions, while a peer under another CA, or a plain TCP peer, never gets a
//! session, and zenoh's log says why (which is all it says: `zenoh::open` only times out).

use std::fmt::Write as _;
use std::net::TcpListener;
use std::path::Path;
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

use teleop_link::config::{Endpoint, session_config};
use teleop_link::credentials::{Credentials, HOW_TO_MAKE};
use zenoh::Wait;

/// Runs `HOW_TO_MAKE` in `dir`, as a user would.
fn make_credentials(dir: &Path) {
    let out = std::process::Command::new("sh")
        .args(["-ec", HOW_TO_MAKE])
        .current_dir(dir)
        .output()
        .expect("running sh (is openssl installed?)");
    assert!(
        out.status.success(),
        "HOW_TO_MAKE failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn credentials(dir: &Path, site: &str) -> Credentials {
    Credentials::from_dir(dir, site).unwrap_or_else(|e| panic!("{e:#}"))
}

/// A loopback port nobody listens on (the kernel's pick, released for zenoh to take).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// What zenoh logged, as `LEVEL target: message` lines. One recorder for the whole process
/// (tracing's global subscriber can be set once), so the tests take turns (`one_at_a_time`).
struct Recorder(Mutex<Vec<String>>);

fn recorder() -> &'static Recorder {
    static RECORDER: OnceLock<&'static Recorder> = OnceLock::new();
    RECORDER.get_or_init(|| {
        let r: &'static Recorder = Box::leak(Box::new(Recorder(Mutex::new(Vec::new()))));
        tracing::subscriber::set_global_default(RecorderRef(r)).unwrap();
        r
    })
}

impl Recorder {
    fn take(&self) -> Vec<String> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

struct RecorderRef(&'static Recorder);

impl tracing::Subscriber for RecorderRef {
    fn enabled(&self, metadata: &tracing::Metadata<'_>) -> bool {
        // Retries and handshake failures are logged at debug level only.
        metadata.target().starts_with("zenoh") && *metadata.level() <= tracing::Level::DEBUG
    }
    fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        tracing::span::Id::from_u64(1)
    }
    fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}
    fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}
    fn event(&self, event: &tracing::Event<'_>) {
        let meta = event.metadata();
        let mut line = format!("{} {}:", meta.level(), meta.target());
        event.record(
            &mut |field: &tracing::field::Field, value: &dyn std::fmt::Debug| {
                let _ = write!(line, " {}={value:?}", field.name());
            },
        );
        self.0
            .0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(line);
    }
    fn enter(&self, _: &tracing::span::Id) {}
    fn exit(&self, _: &tracing::span::Id) {}
}

/// The tests share the recorder and would read each other's lines.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static TURN: Mutex<()> = Mutex::new(());
    let turn = TURN.lock().unwrap_or_else(|e| e.into_inner());
    recorder().take();
    turn
}

fn listen(port: u16, credentials: &Credentials) -> zenoh::Session {
    let endpoint = Endpoint::Listen(format!("tls/127.0.0.1:{port}"));
    let config = session_config(&endpoint, 30.0, Some(credentials)).unwrap();
    zenoh::open(config).wait().expect("the listening end opens")
}

fn connect(
    locator: &str,
    wait_s: f64,
    credentials: Option<&Credentials>,
) -> zenoh::Result<zenoh::Session> {
    let endpoint = Endpoint::Connect(locator.to_string());
    let config = session_config(&endpoint, wait_s, credentials).unwrap();
    zenoh::open(config).wait()
}

/// The lines of zenoh's log that say why a link did not come up: the connecting end's retries
/// (debug level) and the listening end's failed accepts (warn level, with a misleading hint
/// about the open file limit, since zenoh 1.10 reports every failed accept alike).
fn refusals(log: &[String]) -> Vec<&String> {
    log.iter()
        .filter(|l| {
            l.contains("Unable to connect to configured peer")
                || l.starts_with("WARN zenoh_link_tls::unicast")
        })
        .collect()
}

/// `refusals` that contain `what`.
fn refusals_with<'a>(log: &'a [String], what: &str) -> Vec<&'a String> {
    refusals(log)
        .into_iter()
        .filter(|l| l.contains(what))
        .collect()
}

#[test]
fn credentials_from_one_ca_carry_a_put() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    make_credentials(dir.path());
    let port = free_port();

    let master = listen(port, &credentials(dir.path(), "master"));
    let subscriber = master.declare_subscriber("teleop/test/**").wait().unwrap();
    let slave = connect(
        &format!("tls/127.0.0.1:{port}"),
        30.0,
        Some(&credentials(dir.path(), "slave")),
    )
    .expect("the connecting end opens a session with the listening one");

    // The subscription reaches the other end some time after the session opens: put until
    // a sample arrives.
    let deadline = Instant::now() + Duration::from_secs(60);
    let sample = loop {
        slave
            .put("teleop/test/hello", vec![7u8, 8, 9])
            .wait()
            .unwrap();
        if let Ok(Some(s)) = subscriber.recv_timeout(Duration::from_millis(100)) {
            break s;
        }
        assert!(Instant::now() < deadline, "no sample in 60 s");
    };
    assert_eq!(sample.key_expr().as_str(), "teleop/test/hello");
    assert_eq!(sample.payload().to_bytes().as_ref(), &[7u8, 8, 9]);
    slave.close().wait().unwrap();
    master.close().wait().unwrap();
}

#[test]
fn a_peer_under_another_ca_gets_no_session() {
    let _turn = one_at_a_time();
    let (ours, theirs) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    make_credentials(ours.path());
    make_credentials(theirs.path());
    let port = free_port();
    let locator = format!("tls/127.0.0.1:{port}");
    let master = listen(port, &credentials(ours.path(), "master"));

    // Wholly under another CA: the connecting end rejects the listener's certificate. (Both
    // throw-away CAs are named alike, so rustls finds the issuer and the signature fails.)
    let started = Instant::now();
    let refused = connect(&locator, 2.0, Some(&credentials(theirs.path(), "slave")));
    assert!(refused.is_err(), "a session under another CA opened");
    assert!(
        started.elapsed() >= Duration::from_secs(2),
        "it gave up before wait_s"
    );
    let log = recorder().take();
    show("another CA", &log);
    assert!(
        !refusals_with(&log, "Unable to connect to configured peer")
            .iter()
            .any(|l| !l.contains("invalid peer certificate")),
        "every retry of the connecting end says why: {log:#?}"
    );
    assert!(
        !refusals_with(&log, "invalid peer certificate").is_empty(),
        "{log:#?}"
    );

    // Trusting our CA but presenting their certificate: the listener rejects it, and its alert
    // is all the connecting end learns.
    let mixed = Credentials {
        ca: ours.path().join("ca.pem"),
        ..credentials(theirs.path(), "slave")
    };
    let refused = connect(&locator, 2.0, Some(&mixed));
    assert!(
        refused.is_err(),
        "a session with a certificate of another CA opened"
    );
    let log = recorder().take();
    show("their certificate, our CA", &log);
    assert!(
        !refusals_with(&log, "invalid peer certificate").is_empty(),
        "the listening end says why: {log:#?}"
    );
    assert!(
        !refusals_with(&log, "received fatal alert").is_empty(),
        "the connecting end hears the alert: {log:#?}"
    );
    master.close().wait().unwrap();
}

/// Prints the distinct `refusals` of `log` (`--nocapture` shows them), file locations cut.
fn show(case: &str, log: &[String]) {
    let mut seen = std::collections::BTreeSet::new();
    for line in refusals(log) {
        let line = line.split(" at /").next().unwrap_or(line);
        let line = line.split_once("! ").map_or(line, |(_, why)| why);
        if seen.insert(line.to_string()) {
            eprintln!("{case}: {line}");
        }
    }
}

#[test]
fn a_plain_tcp_peer_gets_no_session_from_a_tls_listener() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    make_credentials(dir.path());
    let port = free_port();
    let master = listen(port, &credentials(dir.path(), "master"));

    let refused = connect(&format!("tcp/127.0.0.1:{port}"), 2.0, None);
    assert!(
        refused.is_err(),
        "a plain TCP session with a TLS listener opened"
    );
    // The listener logs its refusal from its own task, which a loaded machine may run after
    // the connecting end has given up: waited for (up to 20 s, a hang guard), not assumed.
    let mut log = recorder().take();
    let until = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while refusals_with(&log, "InvalidContentType").is_empty() && std::time::Instant::now() < until
    {
        std::thread::sleep(std::time::Duration::from_millis(20));
        log.extend(recorder().take());
    }
    show("plain TCP", &log);
    assert!(
        !refusals_with(&log, "InvalidContentType").is_empty(),
        "the listening end saw no TLS: {log:#?}"
    );
    master.close().wait().unwrap();
}

#[test]
fn no_peer_at_all_reads_differently_from_a_refused_one() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    make_credentials(dir.path());
    let port = free_port();

    let refused = connect(
        &format!("tls/127.0.0.1:{port}"),
        2.0,
        Some(&credentials(dir.path(), "slave")),
    );
    assert!(refused.is_err(), "a session with nobody opened");
    let log = recorder().take();
    show("nobody", &log);
    assert!(
        !refusals_with(&log, "Connection refused").is_empty(),
        "the retries say nobody listens: {log:#?}"
    );
    assert!(
        refusals_with(&log, "certificate").is_empty(),
        "nothing about certificates: {log:#?}"
    );
}

#[test]
fn from_dir_checks_the_signature_and_the_key() {
    let (ours, theirs) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    make_credentials(ours.path());
    make_credentials(theirs.path());
    credentials(ours.path(), "master");
    credentials(ours.path(), "slave");

    // Their certificates in our folder: not signed by our CA.
    let mixed = tempfile::tempdir().unwrap();
    std::fs::copy(ours.path().join("ca.pem"), mixed.path().join("ca.pem")).unwrap();
    for f in ["slave.pem", "slave.key"] {
        std::fs::copy(theirs.path().join(f), mixed.path().join(f)).unwrap();
    }
    let e = format!(
        "{:#}",
        Credentials::from_dir(mixed.path(), "slave").unwrap_err()
    );
    assert!(
        e.contains("slave.pem") && e.contains("not signed by the CA"),
        "{e}"
    );

    // The other site's key next to this site's certificate.
    std::fs::copy(
        ours.path().join("slave.pem"),
        mixed.path().join("slave.pem"),
    )
    .unwrap();
    std::fs::copy(
        ours.path().join("master.key"),
        mixed.path().join("slave.key"),
    )
    .unwrap();
    let e = format!(
        "{:#}",
        Credentials::from_dir(mixed.path(), "slave").unwrap_err()
    );
    assert!(
        e.contains("slave.key") && e.contains("not the key of"),
        "{e}"
    );
}
