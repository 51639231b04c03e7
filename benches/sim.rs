//! Ticks per second of the in-process reference simulation on the paper scenario.
//!
//! `cargo bench --bench sim`; one iteration is the whole 20 s run (20 000 ticks).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use teleop_reference::simulate;
use teleop_scenario::Scenario;

fn paper_run(c: &mut Criterion) {
    let scenario = Scenario::paper();
    let ticks = scenario.run.ticks();
    let mut group = c.benchmark_group("sim");
    group.throughput(Throughput::Elements(ticks));
    group.sample_size(20);
    group.bench_function("paper-fig4 (20 000 ticks)", |b| {
        b.iter(|| {
            let mut last = 0.0;
            let outcome = simulate(black_box(&scenario), |row| last = row.x_s[0]);
            black_box((outcome, last))
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    // Criterion's own plots need system fonts; the figures that matter are in the README.
    config = Criterion::default().without_plots();
    targets = paper_run
}
criterion_main!(benches);
