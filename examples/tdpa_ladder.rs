//! The delay ladder of docs/passivity.md: one scenario at each one-way delay, with and without
//! the passivity layer, and the delay-aligned errors, the observer's minimum and the drift.
//!
//! `cargo run --release --example tdpa_ladder -- [SCENARIO|paper] [--loss P] [--set KEY=VALUE]..`

use std::path::Path;

use teleop_reference::{Outcome, simulate_ticks};
use teleop_scenario::Scenario;

const DELAYS_MS: [u64; 8] = [0, 5, 10, 25, 50, 100, 250, 500];

fn main() {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let mut loss = 0.0;
    let mut sets: Vec<String> = Vec::new();
    let mut delays: Vec<u64> = DELAYS_MS.to_vec();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--loss" => loss = args.next().unwrap().parse().unwrap(),
            "--set" => sets.push(args.next().unwrap()),
            "--delays" => {
                delays = args
                    .next()
                    .unwrap()
                    .split(',')
                    .map(|d| d.parse().unwrap())
                    .collect()
            }
            p => path = Some(p.to_string()),
        }
    }
    println!(
        "{:>6} {:>5} {:>26} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "delay",
        "tdpa",
        "outcome",
        "pos_rms_mm",
        "force_rms_N",
        "min_obs_J",
        "dissip_J",
        "drift_mm"
    );
    for &ms in &delays {
        for tdpa in ["off", "tdpa"] {
            let mut o = sets.clone();
            o.push(format!("controller.passivity=\"{tdpa}\""));
            let probe = load(path.as_deref(), &o);
            let ticks = (ms as f64 * 1e-3 / probe.run.period_s()).round() as u64;
            for ch in ["master/to-slave", "slave/to-master"] {
                if ticks > 0 {
                    o.push(format!(
                        "fault+={{kind=\"delay\",channel=\"{ch}\",ticks={ticks}}}"
                    ));
                }
                if loss > 0.0 {
                    o.push(format!(
                        "fault+={{kind=\"drop\",channel=\"{ch}\",probability={loss}}}"
                    ));
                }
            }
            let scenario = load(path.as_deref(), &o);
            let mut rows = Vec::new();
            let mut min_obs = f64::INFINITY;
            let mut dissipated = 0.0;
            let mut drift = 0.0;
            let outcome = simulate_ticks(&scenario, |row, tm, ts| {
                rows.push(*row);
                min_obs = min_obs
                    .min(tm.passivity.observed)
                    .min(ts.passivity.observed);
                dissipated = tm.passivity.dissipated + ts.passivity.dissipated;
                drift = tm.passivity.drift.max(ts.passivity.drift);
            });
            let d = ticks as usize;
            let (mut pe, mut fe, mut n) = (0.0, 0.0, 0usize);
            for k in d..rows.len() {
                let p = rows[k - d].x_m[0] - rows[k].x_s[0];
                let f = rows[k].f_h[0] - rows[k - d].f_e[0];
                pe += p * p;
                fe += f * f;
                n += 1;
            }
            let n = n.max(1) as f64;
            let word = match &outcome {
                Outcome::Completed => "completed".to_string(),
                Outcome::SafeStop { tick, robot, trip } => format!("stop {robot} {tick} {trip:?}"),
                o => format!("{o:?}"),
            };
            println!(
                "{:>6} {:>5} {:>26} {:>12.4} {:>12.4} {:>12.3e} {:>12.4} {:>10.3}",
                ms,
                tdpa,
                word,
                (pe / n).sqrt() * 1e3,
                (fe / n).sqrt(),
                if tdpa == "off" { 0.0 } else { min_obs },
                dissipated,
                drift * 1e3
            );
        }
    }
}

fn load(path: Option<&str>, overrides: &[String]) -> Scenario {
    match path {
        None | Some("paper") => Scenario::parse(
            &Scenario::paper().to_toml(),
            "paper",
            Path::new("."),
            overrides,
        ),
        Some(p) => Scenario::load(Path::new(p), overrides),
    }
    .unwrap_or_else(|e| panic!("{e:?}"))
}
