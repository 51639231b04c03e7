//! A robot's driver (docs/drivers.md): started before the roles, from the scenario's
//! `driver.command`, and met like a role — it says it is ready on `READY`, announcing its
//! publisher of the arm's joints, and takes the same start sample. The supervisor waits for it
//! before any role starts, so that a driver that does not answer costs nothing but itself.

use std::time::Duration;

use anyhow::{Result, bail};
use teleop_scenario::{Process, Scenario};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::publisher_id_value;
use teleop_transport::pin::publisher_pid;
use tracing::info;

use super::launch::{Placement, RoleProcess, spawn_driver, stop_all};
use super::recorder::Recorder;
use super::watch::{Control, outputs};

/// Starts the drivers `scenario`'s external plants name and waits for each one's ready word,
/// pinning the recorder and the start sample's table to its publisher. On failure every driver
/// started is stopped and the error names the robot, the command and what happened.
pub fn start_drivers(
    scenario: &Scenario,
    run_id: u64,
    scenario_path: &std::path::Path,
    placement: &Placement,
    control: &mut Control,
    recorder: &mut Recorder,
) -> Result<Vec<RoleProcess>> {
    let mut drivers = Vec::new();
    for driver in Process::DRIVERS {
        let robot = driver.driven().expect("a driver moves a robot");
        let Some(config) = scenario.driver_of(robot) else {
            continue;
        };
        let met = spawn_driver(driver, &config.command, run_id, scenario_path, placement).and_then(
            |child| {
                drivers.push(child);
                let within = Duration::from_secs_f64(config.ready_within_s);
                meet(
                    scenario,
                    drivers.last_mut().expect("just pushed"),
                    within,
                    control,
                    recorder,
                )
            },
        );
        if let Err(e) = met {
            stop_all(&mut drivers, Duration::from_secs(2));
            return Err(e.context(format!(
                "{}.driver.command = {:?}",
                robot.name(),
                config.command
            )));
        }
        info!(robot = robot.name(), "the driver is ready");
    }
    Ok(drivers)
}

/// Waits for `driver`'s ready word, keeping every other word for the watch.
fn meet(
    scenario: &Scenario,
    driver: &mut RoleProcess,
    within: Duration,
    control: &mut Control,
    recorder: &mut Recorder,
) -> Result<()> {
    let (pid, process) = (driver.pid() as u32, driver.process);
    let robot = process.driven().expect("a driver").name();
    let until = monotonic_ns() + within.as_nanos() as u64;
    loop {
        control.ready.wait_wakeup(Some(20_000_000));
        while let Some((word, _)) = control.ready.try_receive()? {
            let origin = control.ready.last_origin;
            let own = |id| publisher_id_value(id) != 0 && publisher_pid(id) == pid;
            if word.pid != pid || word.process != process.index() as u32 {
                control.early.push((word, origin));
                continue;
            }
            if !own(origin) || !outputs(scenario, process).all(|c| own(word.outputs[c.index()])) {
                bail!(
                    "the {robot}'s driver announced publishers that are not its own: a driver \
                     publishes {} itself",
                    outputs(scenario, process)
                        .map(|c| c.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            for c in outputs(scenario, process) {
                control.pins[c.index()] = word.outputs[c.index()];
                recorder.pin(c, word.outputs[c.index()]);
            }
            return Ok(());
        }
        if driver.poll() {
            let end = driver.exit.expect("reaped");
            bail!(
                "the {robot}'s driver ended before it said it was ready ({})",
                end.describe()
            );
        }
        if monotonic_ns() > until {
            bail!(
                "the {robot}'s driver did not say it was ready within {} s \
                 ({robot}.driver.ready_within_s)",
                within.as_secs_f64()
            );
        }
    }
}
