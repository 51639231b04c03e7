//! `run.json` and `iceoryx2.toml` in the run folder: where an outside client finds a live run
//! (its iceoryx2 file prefix and root, a config file iceoryx2 loads, every channel's service
//! name and payload type) and, in `state`, whether it still runs (docs/clients.md).

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use teleop_scenario::{Channel, Mode, Scenario};
use teleop_transport::payload::carried;
use teleop_transport::service::{Settings, file_prefix, root_dir, run_config, service_name};

/// The file a client reads.
pub const RUN_JSON: &str = "run.json";
/// The run's iceoryx2 configuration, as iceoryx2's own `Config::from_file` reads it.
pub const CONFIG_TOML: &str = "iceoryx2.toml";

/// `run.json`.
#[derive(Debug, Serialize)]
struct RunInfo {
    /// 16 hex digits.
    run_id: String,
    /// `running` while the run goes; then the summary's `outcome` (or `failed`).
    state: &'static str,
    /// The supervisor's pid: a client can tell a live run from one whose supervisor was killed.
    supervisor_pid: u32,
    /// `lockstep` or `realtime`.
    mode: &'static str,
    /// The tick period, µs.
    period_us: u64,
    /// Ticks the run is to last.
    ticks: u64,
    iceoryx2: Iceoryx2Info,
    channels: Vec<ChannelInfo>,
}

#[derive(Debug, Serialize)]
struct Iceoryx2Info {
    /// `global.prefix` of the run's config: every file of the run starts with it.
    prefix: String,
    /// `global.root-path` of the run's config.
    root_path: String,
    /// The config file, absolute.
    config: String,
    /// The iceoryx2 service type to open the channels with.
    service_type: &'static str,
    /// How a client learns of new samples.
    wake_ups: &'static str,
}

#[derive(Debug, Serialize)]
struct ChannelInfo {
    /// Its name in docs/runtime.md §1.
    name: &'static str,
    /// The iceoryx2 publish-subscribe service name.
    service: String,
    /// The payload's iceoryx2 type name (docs/clients.md has its layout).
    type_name: &'static str,
    /// The payload's size, bytes.
    size: usize,
    /// The process that publishes it.
    publisher: &'static str,
    /// Subscribers the service admits in all (the recorder and its consumers hold some).
    max_subscribers: usize,
}

/// Writes `iceoryx2.toml` and `run.json` (`state = "running"`) into `dir`; call once the run's
/// services exist, so that a client that finds the file can open them.
pub fn announce(dir: &Path, scenario: &Scenario, run_id: u64) -> Result<()> {
    let config = run_config(run_id)?;
    let config_path = std::path::absolute(dir.join(CONFIG_TOML))?;
    let toml = toml::to_string(&config).context("writing the run's iceoryx2 config as TOML")?;
    write_atomically(&config_path, toml.as_bytes())?;
    let info = RunInfo {
        run_id: format!("{run_id:016x}"),
        state: "running",
        supervisor_pid: std::process::id(),
        mode: match scenario.run.mode {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        },
        period_us: scenario.run.period_us,
        ticks: scenario.run.ticks(),
        iceoryx2: Iceoryx2Info {
            prefix: file_prefix(run_id),
            root_path: format!("{}/", root_dir(run_id).display()),
            config: config_path.to_string_lossy().into_owned(),
            service_type: "ipc",
            wake_ups: "poll: the run's events are teleop's own futex service type, which a \
                       standard ipc node cannot open",
        },
        channels: Channel::ALL
            .iter()
            .map(|c| {
                let spec = c.spec();
                let (type_name, size) = carried(spec.carries);
                ChannelInfo {
                    name: spec.name,
                    service: service_name(run_id, spec.name),
                    type_name,
                    size,
                    publisher: spec.producer.name(),
                    max_subscribers: Settings::RUN.max_subscribers,
                }
            })
            .collect(),
    };
    write_atomically(&dir.join(RUN_JSON), &serde_json::to_vec_pretty(&info)?)
}

/// Sets `run.json`'s `state` to how the run ended. A folder without one is left alone.
pub fn conclude(dir: &Path, state: &str) -> Result<()> {
    let path = dir.join(RUN_JSON);
    let Ok(bytes) = std::fs::read(&path) else {
        return Ok(());
    };
    let mut info: serde_json::Value = serde_json::from_slice(&bytes)?;
    info["state"] = state.into();
    write_atomically(&path, &serde_json::to_vec_pretty(&info)?)
}

/// A reader sees the old file or the new one, never half of one.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::{FilePath, SemanticString};

    #[test]
    fn the_config_file_is_the_runs_config_as_iceoryx2_reads_it() {
        let dir = tempfile::tempdir().unwrap();
        let scenario = Scenario::parse(
            teleop_scenario::PAPER_FIG4,
            "<embedded>",
            Path::new("."),
            &[],
        )
        .unwrap();
        announce(dir.path(), &scenario, 0xabc).unwrap();
        let path = dir.path().join(CONFIG_TOML);
        let file = FilePath::new(path.to_str().unwrap().as_bytes()).unwrap();
        let read = iceoryx2::config::Config::from_file(&file).unwrap();
        assert_eq!(read, run_config(0xabc).unwrap());
        let info: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join(RUN_JSON)).unwrap()).unwrap();
        assert_eq!(info["state"], "running");
        assert_eq!(info["iceoryx2"]["config"], path.to_str().unwrap());
        assert_eq!(
            info["channels"].as_array().unwrap().len(),
            Channel::ALL.len()
        );
        let channels = info["channels"].as_array().unwrap();
        let name = Channel::SlaveTool.name();
        let tool = channels.iter().find(|c| c["name"] == name).unwrap();
        assert_eq!(tool["type_name"], "teleop::KinematicsSample");
        assert_eq!(tool["service"], format!("teleop/{:016x}/{name}", 0xabc));
        conclude(dir.path(), "completed").unwrap();
        let info: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join(RUN_JSON)).unwrap()).unwrap();
        assert_eq!(info["state"], "completed");
        assert_eq!(info["run_id"], format!("{:016x}", 0xabc));
    }
}
