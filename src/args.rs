//! The arguments of each subcommand, as clap parses them, and what turns them into a scenario.

use std::path::PathBuf;

use clap::Args;
use teleop_scenario::{Mode, Process, Scenario, ScenarioError};

/// What every command that runs a scenario takes.
#[derive(Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML); default: the paper's Fig. 4 set-up.
    pub scenario: Option<PathBuf>,
    /// Output folder; default `runs/<timestamp>-<scenario>/`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scenario key, e.g. `--set controller.kind=baseline` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Inject a fault, e.g. `--fault kind=kill,process=slave,at_s=1` (repeatable; the keys of
    /// a `[[fault]]` entry).
    #[arg(long = "fault", value_name = "KEY=VALUE,..")]
    pub faults: Vec<String>,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Do not write run.mcap (the Foxglove/Lichtblick recording).
    #[arg(long)]
    pub no_mcap: bool,
}

impl ScenarioArgs {
    /// The resolved scenario: the file (or the paper's), the faults and the overrides.
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        let mut overrides = self.overrides.clone();
        overrides.extend(self.faults.iter().map(|spec| fault_override(spec)));
        match &self.scenario {
            Some(path) => Scenario::load(path, &overrides),
            None => Scenario::parse(
                teleop_scenario::PAPER_FIG4,
                "<embedded paper-fig4>",
                std::path::Path::new("."),
                &overrides,
            ),
        }
    }

    /// `load`, paced as `mode` says if given.
    pub fn load_in(&self, mode: Option<ModeArg>) -> Result<Scenario, ScenarioError> {
        let mut scenario = self.load()?;
        if let Some(mode) = mode {
            scenario.run.mode = match mode {
                ModeArg::Lockstep => Mode::Lockstep,
                ModeArg::Realtime => Mode::Realtime,
            };
        }
        Ok(scenario)
    }

    /// The run's name and folder, created with the resolved scenario in it.
    pub fn run_dir(&self, scenario: &Scenario) -> anyhow::Result<(String, PathBuf)> {
        let name = Scenario::name_of(self.scenario.as_deref());
        let dir = self
            .out
            .clone()
            .unwrap_or_else(|| teleop_record::summary::default_run_dir(&name));
        teleop_record::summary::create_run_dir(&dir, scenario)?;
        Ok((name, dir))
    }
}

/// `kind=kill,process=slave,at_s=1` → `fault+={kind="kill",process="slave",at_s=1}`.
fn fault_override(spec: &str) -> String {
    let fields: Vec<String> = spec
        .split(',')
        .map(|item| match item.split_once('=') {
            Some((k, v)) => format!("{}={}", k.trim(), teleop_scenario::parse_value(v.trim())),
            None => item.trim().to_string(),
        })
        .collect();
    format!("fault+={{{}}}", fields.join(","))
}

/// `teleop run`.
#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Pacing: as fast as the data allow, or at 1/T from a shared t0 (default: the scenario's).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Pin the four roles to one CPU (`off`: let the scheduler place them). One CPU is
    /// faster on small VMs, where waking an idle vCPU costs tens of µs.
    #[arg(long, default_value = "0")]
    pub pin: String,
    /// Realtime: SCHED_FIFO at PRIO (1-99) for the roles, PRIO-1 for the supervisor,
    /// every process's memory locked. Not permitted, the run goes on as without it and says
    /// so in one line; summary.json `processes.*.sched` says what each process got.
    #[arg(long, value_name = "PRIO", allow_negative_numbers = true,
        value_parser = clap::value_parser!(i32).range(1..=99))]
    pub rt: Option<i32>,
}

/// `teleop site`.
#[derive(Args)]
pub struct SiteArgs {
    /// Which site this host is.
    #[arg(value_enum)]
    pub site: SiteArg,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Pacing: as fast as the data allow, or at 1/T from the master site's t0.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Wait for the other site at this zenoh endpoint, e.g. `tcp/10.0.0.1:7447`.
    #[arg(
        long,
        value_name = "ENDPOINT",
        required_unless_present = "connect",
        conflicts_with = "connect"
    )]
    pub listen: Option<String>,
    /// Reach the other site at this zenoh endpoint, retrying until it answers.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Option<String>,
    /// How long to wait for the other site, s (then exit 1).
    #[arg(long, default_value_t = 30.0)]
    pub wait_s: f64,
    /// TLS credentials for a `tls/` endpoint: DIR/ca.pem, DIR/<site>.pem, DIR/<site>.key.
    #[arg(long, value_name = "DIR")]
    pub credentials: Option<PathBuf>,
    /// Realtime: SCHED_FIFO at PRIO (1-99) for the roles and the link, PRIO-1 for the supervisor,
    /// every process's memory locked. Not permitted, the run goes on as without it and says
    /// so in one line; summary.json `processes.*.sched` says what each process got.
    #[arg(long, value_name = "PRIO", allow_negative_numbers = true,
        value_parser = clap::value_parser!(i32).range(1..=99))]
    pub rt: Option<i32>,
}

/// `teleop link` (started by `teleop site`).
#[derive(Args)]
pub struct LinkArgs {
    /// The site it serves.
    #[arg(long, value_enum)]
    pub site: SiteArg,
    /// The run id (hex).
    #[arg(long, value_parser = parse_hex)]
    pub run_id: u64,
    /// The run's resolved scenario.
    #[arg(long)]
    pub scenario: PathBuf,
    /// The scenario's hash (hex), which the peer must share.
    #[arg(long, value_parser = parse_hex)]
    pub hash: u64,
    #[arg(long)]
    pub listen: Option<String>,
    #[arg(long)]
    pub connect: Option<String>,
    #[arg(long)]
    pub wait_s: f64,
    #[arg(long)]
    pub credentials: Option<PathBuf>,
    /// Lock its memory (`--rt`).
    #[arg(long)]
    pub lock_memory: bool,
}

/// `teleop role` (started by `teleop run`).
#[derive(Args)]
pub struct RoleArgs {
    /// operator, master, slave or environment.
    #[arg(value_enum)]
    pub process: ProcessArg,
    /// The run id (hex), handed out by the supervisor.
    #[arg(long, value_parser = parse_hex)]
    pub run_id: u64,
    /// The run's resolved scenario.
    #[arg(long)]
    pub scenario: PathBuf,
    /// A restarted process: the first tick it runs.
    #[arg(long)]
    pub resume_tick: Option<u64>,
    /// A restarted robot: `x1,x2,v1,v2,θ1,θ2,θ3` as the run recorded them, then a URDF arm's
    /// `q1,…,qn`.
    #[arg(long, allow_hyphen_values = true)]
    pub resume_state: Option<String>,
    /// Lock its memory (`--rt`): locks end at exec, so the role takes them itself.
    #[arg(long)]
    pub lock_memory: bool,
}

/// `teleop clean-run` (started by a site's link).
#[derive(Args)]
pub struct CleanRunArgs {
    /// The run id (hex).
    #[arg(value_parser = parse_hex)]
    pub run_id: u64,
}

/// `teleop recover`.
#[derive(Args)]
pub struct RecoverArgs {
    /// The run folder (holds scenario.toml and trace.csv, but no summary.json).
    pub run_dir: PathBuf,
}

/// `teleop model`.
#[derive(Args)]
pub struct ModelArgs {
    /// The URDF file.
    pub urdf: PathBuf,
    /// The tip link: the chain runs from the root link to it.
    #[arg(long, value_name = "LINK")]
    pub tip: String,
    /// Joint positions root to tip, rad or m: `--q 0.1,-0.2,..` or `--q 0.1 --q -0.2 ..`
    /// (default: each joint at 0, clamped into its limits).
    #[arg(
        long,
        value_name = "Q,..",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub q: Vec<f64>,
    /// Joint speeds, rad/s or m/s, as --q (default: zeros).
    #[arg(
        long,
        value_name = "QD,..",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub qd: Vec<f64>,
    /// Joint accelerations, rad/s² or m/s², as --q (default: zeros).
    #[arg(
        long,
        value_name = "QDD,..",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub qdd: Vec<f64>,
    /// Print JSON for tools (schema `teleop-model/1`, docs/running.md) instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// `teleop top`.
#[derive(Args)]
pub struct TopArgs {
    /// The run to watch: its run id in hex (a unique prefix will do) or its run folder;
    /// default: the only running set, or a list to choose from.
    #[arg(long, value_name = "ID")]
    pub run: Option<String>,
}

/// `--mode`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ModeArg {
    Lockstep,
    Realtime,
}

/// A site of `teleop site`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SiteArg {
    Master,
    Slave,
}

impl SiteArg {
    /// The site as the run record names it.
    pub fn site(self) -> teleop_record::summary::Site {
        match self {
            SiteArg::Master => teleop_record::summary::Site::Master,
            SiteArg::Slave => teleop_record::summary::Site::Slave,
        }
    }

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        self.site().name()
    }
}

/// A role of `teleop role`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ProcessArg {
    Operator,
    Master,
    Slave,
    Environment,
}

impl From<ProcessArg> for Process {
    fn from(p: ProcessArg) -> Process {
        match p {
            ProcessArg::Operator => Process::Operator,
            ProcessArg::Master => Process::Master,
            ProcessArg::Slave => Process::Slave,
            ProcessArg::Environment => Process::Environment,
        }
    }
}

fn parse_hex(s: &str) -> Result<u64, String> {
    u64::from_str_radix(s, 16).map_err(|e| e.to_string())
}
