//! `teleop site` and the processes it brings: the flags checked before anything starts, the
//! supervisor's options for one site, the link process (`teleop link`, with `--features net`)
//! and the clean-up a link leaves behind when its supervisor was killed (`teleop clean-run`).

use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Result;
use teleop_scenario::{Mode, Process, Scenario, ScenarioError};
use teleop_supervisor::{RunOptions, SiteRun};

use crate::args::{LinkArgs, SiteArg, SiteArgs};

const SITE_HELP: &str = "\
The master site runs the operator and the master, the slave site the slave and the environment;
both record the whole run (each site's link republishes the other site's channels), and the
master site's run folder holds trace.csv, summary.json (with `link`: clock offset, round trip,
samples sent, received, lost, reordered, rejected, and dropped by the link before it could send
them) and latency.hlog (with the network hop it
received as link/slave-to-master; the slave site's has link/master-to-slave). Either site may
listen; both must run the same scenario (a hash of the resolved scenario is compared in the
handshake: exit 2 on both sides if they differ). No peer within --wait-s: exit 1.

Example, one host per site:
  robot$    teleop site slave  --listen  tcp/0.0.0.0:7447
  operator$ teleop site master --connect tcp/ROBOT:7447

Encrypted, both peers authenticated: tls/ endpoints and --credentials DIR on both sites, DIR
holding ca.pem and the site's own master.pem + master.key or slave.pem + slave.key. To make
them:
";

/// `teleop site --help`'s closing text.
pub fn help() -> String {
    #[cfg(feature = "net")]
    let recipe = teleop_link::credentials::HOW_TO_MAKE;
    #[cfg(not(feature = "net"))]
    let recipe = "(build with --features net to see the openssl commands)\n";
    format!("{SITE_HELP}{recipe}")
}

/// The endpoint flag given (`--listen` or `--connect`) and its value.
pub struct Endpoint {
    flag: &'static str,
    value: String,
}

/// Refuses, before any folder exists, flags the link would fail on: an endpoint zenoh cannot
/// parse, UDP in lockstep, a wait that is no time, TLS without credentials or credentials
/// without TLS, credentials that do not make a configuration.
pub fn check(args: &SiteArgs, scenario: &Scenario) -> Result<Endpoint, ScenarioError> {
    let (flag, value) = match (&args.listen, &args.connect) {
        (Some(l), _) => ("--listen", l.clone()),
        (None, Some(c)) => ("--connect", c.clone()),
        (None, None) => unreachable!("clap requires one"),
    };
    let refused = |origin: &str, reason: String| ScenarioError {
        origin: origin.into(),
        key: None,
        reason,
    };
    check_endpoint(&value).map_err(|r| refused(flag, r))?;
    if scenario.run.mode == Mode::Lockstep && value.starts_with("udp/") {
        let reason = format!(
            "`{value}`: lockstep waits for every sample, which UDP may lose: use tcp/ or tls/"
        );
        return Err(refused(flag, reason));
    }
    let wait_s = args.wait_s;
    if !(wait_s > 0.0 && wait_s.is_finite()) {
        let reason = format!("{wait_s}: must be a positive number of seconds");
        return Err(refused("--wait-s", reason));
    }
    match (value.starts_with("tls/"), &args.credentials) {
        (true, None) => {
            let reason =
                format!("`{value}` is a tls/ endpoint: give --credentials DIR (see --help)");
            return Err(refused(flag, reason));
        }
        (false, Some(_)) => {
            let reason = format!("given for `{value}`, which is not a tls/ endpoint");
            return Err(refused("--credentials", reason));
        }
        _ => {}
    }
    if let Some(dir) = &args.credentials {
        check_credentials(dir, args.site.name()).map_err(|r| refused("--credentials", r))?;
    }
    Ok(Endpoint { flag, value })
}

/// The supervisor's options for the site `args` name, whose run folder `dir` holds the
/// resolved `scenario`: its two roles here, the other two through a link started with
/// `endpoint`, all logging with `log_filter`.
pub fn options(
    args: &SiteArgs,
    scenario: &Scenario,
    dir: &Path,
    endpoint: Endpoint,
    log_filter: String,
) -> Result<RunOptions> {
    let site = args.site;
    let mut link_args = vec![
        "--site".to_string(),
        site.name().to_string(),
        "--scenario".to_string(),
        dir.join("scenario.toml").to_string_lossy().into_owned(),
        "--hash".to_string(),
        format!("{:016x}", scenario_hash(scenario)),
        endpoint.flag.to_string(),
        endpoint.value,
        "--wait-s".to_string(),
        args.wait_s.to_string(),
    ];
    if let Some(c) = &args.credentials {
        link_args.push("--credentials".into());
        link_args.push(c.canonicalize()?.to_string_lossy().into_owned());
    }
    let (local, remote) = match site {
        SiteArg::Master => (
            [Process::Operator, Process::Master],
            [Process::Slave, Process::Environment],
        ),
        SiteArg::Slave => (
            [Process::Slave, Process::Environment],
            [Process::Operator, Process::Master],
        ),
    };
    Ok(RunOptions {
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        role_cpu: None,
        site: Some(SiteRun {
            name: site.site(),
            local,
            remote,
            link_args,
            wait_s: args.wait_s,
            given_t0: site == SiteArg::Slave,
        }),
        rt: args.rt,
        mcap: !args.scenario.no_mcap,
        log_filter: Some(log_filter),
    })
}

/// The hash both sites compare in the handshake: FNV-1a (a stable hash, the same on every host
/// and build) over the resolved scenario as written to the run folder.
fn scenario_hash(scenario: &Scenario) -> u64 {
    teleop_wire::layout::Fnv1a::new()
        .bytes(scenario.to_toml().as_bytes())
        .finish()
}

#[cfg(feature = "net")]
fn check_endpoint(endpoint: &str) -> Result<(), String> {
    teleop_link::config::parse_locator(endpoint).map(|_| ())
}

#[cfg(not(feature = "net"))]
fn check_endpoint(_: &str) -> Result<(), String> {
    Err(NO_NET.into())
}

#[cfg(not(feature = "net"))]
const NO_NET: &str =
    "this teleop was built without two sites: build it with `cargo build --release --features net`";

#[cfg(feature = "net")]
fn check_credentials(dir: &Path, site: &str) -> Result<(), String> {
    teleop_link::credentials::Credentials::from_dir(dir, site)
        .map(|_| ())
        .map_err(|e| format!("{e:#}"))
}

#[cfg(not(feature = "net"))]
fn check_credentials(_: &Path, _: &str) -> Result<(), String> {
    Err(NO_NET.into())
}

/// `teleop link`: a site's link process, until its supervisor stops it; its exit code is the
/// link's (`teleop_link::link::EXIT_*`).
#[cfg(feature = "net")]
pub fn link(args: LinkArgs) -> Result<ExitCode> {
    use teleop_link::config::{Credentials, Endpoint, use_one_worker};
    use teleop_link::{Site, link};
    // First: it may execute the process again, which would undo the memory lock.
    use_one_worker()?;
    if args.lock_memory {
        // Its failure shows in the summary (`memory_locked`, read from the link's VmLck).
        let _ = teleop_transport::sys::lock_memory();
    }
    let endpoint = match (args.listen, args.connect) {
        (Some(l), _) => Endpoint::Listen(l),
        (None, Some(c)) => Endpoint::Connect(c),
        (None, None) => anyhow::bail!("the link needs --listen or --connect"),
    };
    let credentials = args
        .credentials
        .map(|dir| Credentials::from_dir(&dir, args.site.name()))
        .transpose()?;
    let link_args = link::LinkArgs {
        site: match args.site {
            SiteArg::Master => Site::Master,
            SiteArg::Slave => Site::Slave,
        },
        run_id: args.run_id,
        scenario_hash: args.hash,
        endpoint,
        wait_s: args.wait_s,
        credentials,
        scenario: args.scenario,
    };
    let parent = std::os::unix::process::parent_id();
    let code = link::run(&link_args)?;
    if std::os::unix::process::parent_id() != parent {
        // The site's supervisor died (its SIGTERM reached us through PR_SET_PDEATHSIG) and took
        // the roles with it. A fresh process removes what the run left on this host once this
        // one is gone too (a process that held the run's nodes keeps some of iceoryx2's files).
        let exe = std::env::current_exe()?;
        std::process::Command::new(exe)
            .args(["clean-run", &format!("{:016x}", args.run_id)])
            .stdin(std::process::Stdio::null())
            .spawn()?;
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::from(code as u8))
}

/// `teleop link` without `--features net`.
#[cfg(not(feature = "net"))]
pub fn link(_: LinkArgs) -> Result<ExitCode> {
    anyhow::bail!(NO_NET)
}

/// `teleop clean-run`: once the link that started it is gone, removes what run `run_id` left on
/// this host (its folder's summary written if none is, its iceoryx2 files), if within 10 s no
/// process of it is alive.
pub fn clean_run(run_id: u64) -> ExitCode {
    // The link that started this goes first: a process that held the run's nodes keeps some
    // of iceoryx2's files until it exits.
    let link = std::os::unix::process::parent_id();
    let until = Instant::now() + Duration::from_secs(10);
    while std::os::unix::process::parent_id() == link && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    loop {
        if teleop_rundir::recover::recover_stale_run(run_id) {
            return ExitCode::SUCCESS;
        }
        // Every node already gone (cleaned by a survivor): only the files are left.
        if !teleop_transport::stale::has_live_nodes(run_id) {
            teleop_transport::service::remove_run_files(run_id);
            return ExitCode::SUCCESS;
        }
        if Instant::now() > until {
            eprintln!("teleop: run {run_id:016x} still has live processes: left as it is");
            return ExitCode::from(1);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
