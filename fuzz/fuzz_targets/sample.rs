//! Any received sample, however corrupt, is rejected or used without a panic, and a robot fed
//! with whatever passes validation never commands a non-finite force.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleop_master::Master;
use teleop_model::link::{Arrival, Link};
use teleop_model::signals::{Bilateral, TaskVector};
use teleop_scenario::{Channel, Scenario};
use teleop_transport::payload::{BilateralSample, TelemetrySample};

fn floats(data: &[u8]) -> impl Iterator<Item = f64> + '_ {
    data.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap()))
}

fuzz_target!(|data: &[u8]| {
    let scenario = Scenario::paper();
    let mut master = Master::new(&scenario);
    let mut link: Link<Bilateral> = scenario.link(Channel::SlaveToMaster);
    let mut values = floats(data);
    for k in 0..8u64 {
        let mut sample = BilateralSample::default();
        for field in [&mut sample.x, &mut sample.v, &mut sample.a, &mut sample.f, &mut sample.index] {
            for v in field.iter_mut() {
                *v = values.next().unwrap_or(0.0);
            }
        }
        sample.header.flags = data.get(k as usize).copied().unwrap_or(0) as u32;
        let force = values
            .next()
            .map(|f| TaskVector::new(f, -f, 0.0, 0.0, 0.0, 0.0));
        master.to_slave(Arrival {
            sample: force,
            age: 0,
            overdue: u64::from(force.is_none()),
        });
        let telemetry = master.step(link.deliver(k, sample.bilateral()));
        assert!(telemetry.command.iter().all(|f| f.is_finite()), "{telemetry:?}");
        // Telemetry read back from arbitrary bytes never panics either.
        let mut t = TelemetrySample::default();
        t.health = data.get(2 * k as usize).copied().unwrap_or(0) as u32;
        t.trip = data.get(2 * k as usize + 1).copied().unwrap_or(0) as u32;
        let _ = t.telemetry();
    }
});
