//! The real bilateral payload (`teleop-transport`'s `BilateralSample`) through the wire format:
//! the layout list compiles against the struct (so it is complete and in order) and its hash is
//! pinned, so a change to the struct is a deliberate change to the wire format.

use teleop_transport::payload::{BilateralSample, FLAG_SAFE, Header};
use teleop_wire::{Frame, Sender, Stream, decode};

/// As the `link` process will declare it.
const BILATERAL_LAYOUT: u64 = teleop_wire::layout_hash!(BilateralSample as "teleop::BilateralSample" {
    header.run_id: u64,
    header.tick: u64,
    header.seq: u64,
    header.publish_ns: u64,
    header.flags: u32,
    header.hop_ns: u32,
    x: [f64; 6],
    v: [f64; 6],
    a: [f64; 6],
    f: [f64; 6],
    index: [f64; 6],
    energy: f64,
});

#[test]
fn the_bilateral_layout_hash_is_pinned() {
    // Changing this number changes the wire format: both sites must run the same build.
    assert_eq!(BILATERAL_LAYOUT, PINNED, "{BILATERAL_LAYOUT:#018x}");
}

const PINNED: u64 = 0x4595_a941_ceaf_e566;

#[test]
fn a_bilateral_sample_crosses_bit_for_bit() {
    // master/to-slave's stable id in the topology.
    let stream = Stream::<BilateralSample>::new(4, BILATERAL_LAYOUT);
    let sample = BilateralSample {
        header: Header {
            run_id: 42,
            tick: 1234,
            seq: 1234,
            publish_ns: 987_654_321,
            flags: FLAG_SAFE,
            hop_ns: 0,
        },
        x: [0.1, -0.2, 0.3, 0.0, -1.5, 3.1],
        v: [1e-3, f64::NAN, 0.0, 0.0, 0.0, 2.0],
        a: [0.0, -0.0, 1.0, 0.0, 0.0, 0.0],
        f: [12.5, -3.0, 0.5, 0.0, 0.1, 0.0],
        index: [0.0, 0.01, 0.0, 0.0, 0.0, 0.0],
        energy: -2e-18,
    };
    let mut sender = Sender::new(stream);
    let mut buf = [0u8; 512];
    let len = sender.encode(&sample, 55, &mut buf).unwrap();
    assert_eq!(len, 40 + 288);
    let Frame {
        seq,
        send_ns,
        payload,
    } = decode(&stream, &buf[..len]).unwrap();
    assert_eq!((seq, send_ns), (0, 55));
    assert_eq!(bytemuck::bytes_of(&payload), bytemuck::bytes_of(&sample));
}
