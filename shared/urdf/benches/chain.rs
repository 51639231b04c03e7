//! The chain's algorithms on the Panda (assets/robots/panda.urdf, tip `panda_hand`, the fingers
//! welded), one call each, at one fixed state drawn at random within the limits: what
//! docs/bench/pinocchio_timing.py times Pinocchio on, for docs/benchmarks.md.
//!
//! `cargo bench -p teleop-urdf --bench chain`. Here rather than in teleop-model, which reads no
//! files: a benchmark of a real arm needs the URDF reader.
//!
//! `ChainData` keeps the joint poses of the last `q` it saw (a tick asks for several things at
//! one state); each call here alternates between `Q` and `Q` one ulp away in its last joint, so
//! that every call computes its poses, as Pinocchio's do.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use teleop_model::chain::ChainData;
use teleop_urdf::chain_from_file;

/// The state, drawn once uniformly within the Panda's position and velocity limits and ±10 rad/s²
/// (seeded), written out so that the Python side uses the very same numbers.
const Q: [f64; 7] = [-0.6647, 1.2312, -1.3457, -2.9694, -1.23, 1.6664, -0.1877];
const QD: [f64; 7] = [0.8167, -1.0652, -0.4859, 1.6945, 1.3757, 1.6526, -2.5216];
const QDD: [f64; 7] = [-4.292, -6.4847, 9.3368, -3.9943, -4.7654, 5.3284, 1.7533];

/// `Q` and its neighbour, in turn.
struct States {
    states: [[f64; 7]; 2],
    next: usize,
}

impl States {
    fn new() -> States {
        let mut nudged = Q;
        nudged[6] = f64::from_bits(Q[6].to_bits() + 1);
        States {
            states: [Q, nudged],
            next: 0,
        }
    }

    fn q(&mut self) -> [f64; 7] {
        self.next ^= 1;
        self.states[self.next]
    }
}

fn panda(c: &mut Criterion) {
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/robots/panda.urdf"
    );
    let chain = chain_from_file(urdf, "panda_hand").expect("the Panda reads");
    let mut data = ChainData::new(&chain);
    let mut states = States::new();
    let mut group = c.benchmark_group("panda");
    group.bench_function("forward_kinematics", |b| {
        b.iter(|| *chain.forward_kinematics(&mut data, black_box(&states.q())))
    });
    group.bench_function("jacobian", |b| {
        b.iter(|| chain.jacobian(&mut data, black_box(&states.q()))[(0, 0)])
    });
    group.bench_function("rnea", |b| {
        b.iter(|| {
            chain.rnea(
                &mut data,
                black_box(&states.q()),
                black_box(&QD),
                black_box(&QDD),
            )[0]
        })
    });
    group.bench_function("nonlinear_effects", |b| {
        b.iter(|| chain.nonlinear_effects(&mut data, black_box(&states.q()), black_box(&QD))[0])
    });
    group.bench_function("gravity_torques", |b| {
        b.iter(|| chain.gravity_torques(&mut data, black_box(&states.q()))[0])
    });
    group.bench_function("crba", |b| {
        b.iter(|| chain.crba(&mut data, black_box(&states.q()))[(0, 0)])
    });
    group.bench_function("regressor", |b| {
        b.iter(|| {
            chain.regressor(
                &mut data,
                black_box(&states.q()),
                black_box(&QD),
                black_box(&QDD),
            )[(0, 0)]
        })
    });
    group.bench_function("regressor_transpose_mul", |b| {
        b.iter(|| {
            chain.regressor_transpose_mul(
                &mut data,
                black_box(&states.q()),
                black_box(&QD),
                black_box(&QDD),
                black_box(&QD),
            )[0]
        })
    });
    group.bench_function("jdot_qdot", |b| {
        b.iter(|| chain.jdot_qdot(&mut data, black_box(&states.q()), black_box(&QD))[0])
    });
    group.finish();
}

criterion_group! {
    name = benches;
    // Criterion's own plots need system fonts; the figures are in docs/benchmarks.md.
    config = Criterion::default().without_plots();
    targets = panda
}
criterion_main!(benches);
