#!/usr/bin/env python3
"""Taps a live teleop run from outside: subscribes to one of its channels with iceoryx2's
Python bindings (PyPI `iceoryx2` 0.10) and prints each sample as it arrives. By default the
slave's tool position, one line a sample: `tick x1 x2` (m, base frame); for another channel a
`# tick field ...` line first, then every field of each sample (arrays one column an element).

    python3 examples/python/tap.py RUN_DIR [--channel slave/tool] [--samples N]

RUN_DIR is the run's folder (`teleop run --out RUN_DIR`): the script waits for its `run.json`,
loads the run's iceoryx2 config from the file it names, and opens the channel's service as a
subscriber only, so it cannot steer or slow the run (docs/clients.md). The run's wake-up events
are teleop's own service type, not iceoryx2's standard one, so the script polls with a short
sleep. It stops after N samples, or when the run ends (`state` leaves `running`, or the
supervisor's pid is gone).

`--layouts` prints the ctypes layouts below as JSON (tests compare them with the Rust structs).
"""

import argparse
import ctypes
import json
import os
import sys
import time

try:
    import iceoryx2 as iox2
except ImportError:
    sys.exit("tap.py: the iceoryx2 Python bindings are missing: pip install iceoryx2==0.10.*")


class Layout(ctypes.Structure):
    """A structure of teleop's: `type_name()` is the Rust type's name, `teleop::` and the class's,
    by which iceoryx2 matches a service's payload type."""

    @classmethod
    def type_name(cls):
        return "teleop::" + cls.__name__


# The payload layouts of docs/clients.md: `#[repr(C)]`, 8-byte aligned, no padding.
class Header(Layout):
    _fields_ = [
        ("run_id", ctypes.c_uint64),
        ("tick", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),
        ("flags", ctypes.c_uint32),
        ("hop_ns", ctypes.c_uint32),
    ]


# A task vector: translation (x, y, z), then rotation (about x, y, z); the planar arm fills
# the first two. A joint vector: up to seven joints, root first.
F6 = ctypes.c_double * 6
F3 = ctypes.c_double * 3
F7 = ctypes.c_double * 7


class KinematicsSample(Layout):
    _fields_ = [("header", Header), ("x", F6), ("v", F6), ("a", F6)]


class ForceSample(Layout):
    _fields_ = [
        ("header", Header),
        ("f", F6),
        ("input_latency_ns", ctypes.c_uint64),
        ("compute_ns", ctypes.c_uint64),
        ("input_rejected", ctypes.c_uint64),
        ("input_foreign", ctypes.c_uint64),
    ]


class BilateralSample(Layout):
    _fields_ = [
        ("header", Header),
        ("x", F6),
        ("v", F6),
        ("a", F6),
        ("f", F6),
        ("index", F6),
        ("energy", ctypes.c_double),
    ]


class ContactSample(Layout):
    _fields_ = [
        ("header", Header),
        ("normal", F3),
        ("offset", ctypes.c_double),
        ("stiffness", ctypes.c_double),
        ("damping", ctypes.c_double),
        ("confidence", ctypes.c_double),
    ]


class TelemetrySample(Layout):
    _fields_ = [
        ("header", Header),
        ("command", F6),
        ("theta", F3),
        ("health", ctypes.c_uint32),
        ("trip", ctypes.c_uint32),
        ("local_latency_ns", ctypes.c_uint64),
        ("remote_latency_ns", ctypes.c_uint64),
        ("wake_late_ns", ctypes.c_uint64),
        ("compute_ns", ctypes.c_uint64),
        ("tick_ns", ctypes.c_uint64),
        ("late_inputs", ctypes.c_uint64),
        ("deadline_misses", ctypes.c_uint64),
        ("local_rejected", ctypes.c_uint64),
        ("remote_rejected", ctypes.c_uint64),
        ("local_foreign", ctypes.c_uint64),
        ("remote_foreign", ctypes.c_uint64),
        ("energy_observed", ctypes.c_double),
        ("energy_dissipated", ctypes.c_double),
        ("drift", ctypes.c_double),
        ("joints", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("q", F7),
        ("torque", F7),
        ("masses", F7),
        ("clamped", ctypes.c_uint64),
    ]


PAYLOADS = {
    t.type_name(): t
    for t in (KinematicsSample, ForceSample, BilateralSample, ContactSample, TelemetrySample)
}


def layouts():
    """Every structure's size and fields (name, offset, size), for the layout test."""
    out = {}
    for t in (Header, *PAYLOADS.values()):
        fields = [(f, getattr(t, f).offset, getattr(t, f).size) for f, _ in t._fields_]
        out[t.type_name()] = {"size": ctypes.sizeof(t), "fields": fields}
    return out


def value(v):
    """A field as text that reads back to the same float (`repr` round-trips)."""
    if isinstance(v, ctypes.Array):
        return " ".join(repr(e) for e in v)
    return repr(v)


def wait_for_run(run_dir, wait_s):
    path = os.path.join(run_dir, "run.json")
    until = time.monotonic() + wait_s
    while not os.path.exists(path):
        if time.monotonic() > until:
            sys.exit(f"tap.py: no {path} within {wait_s} s")
        time.sleep(0.02)
    with open(path) as f:
        return json.load(f)


def still_running(run_dir, pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    with open(os.path.join(run_dir, "run.json")) as f:
        return json.load(f)["state"] == "running"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", nargs="?", help="the run folder, holding run.json")
    parser.add_argument("--channel", default="slave/tool", help="a channel name of run.json")
    parser.add_argument("--samples", type=int, default=0, help="stop after N (0: at the end)")
    parser.add_argument("--wait-s", type=float, default=30.0, help="how long to wait for run.json")
    parser.add_argument("--layouts", action="store_true", help="print the layouts and exit")
    args = parser.parse_args()
    if args.layouts:
        print(json.dumps(layouts()))
        return
    if args.run_dir is None:
        parser.error("give the run folder")

    run = wait_for_run(args.run_dir, args.wait_s)
    if run["state"] != "running":
        sys.exit(f"tap.py: run {run['run_id']} is over ({run['state']})")
    channel = next((c for c in run["channels"] if c["name"] == args.channel), None)
    if channel is None:
        sys.exit(f"tap.py: run.json has no channel {args.channel}")
    payload = PAYLOADS.get(channel["type_name"])
    if payload is None or ctypes.sizeof(payload) != channel["size"]:
        sys.exit(f"tap.py: {channel['type_name']} ({channel['size']} B) is not a layout it knows")

    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    config = iox2.config.from_file(iox2.FilePath.new(run["iceoryx2"]["config"]))
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("tap"))
        .config(config)
        .create(iox2.ServiceType.Ipc)
    )
    service = (
        node.service_builder(iox2.ServiceName.new(channel["service"]))
        .publish_subscribe(payload)
        .open()
    )
    subscriber = service.subscriber_builder().create()
    fields = [f for f, _ in payload._fields_ if f != "header"]
    shown = fields[:1] if payload is KinematicsSample else fields

    if shown != ["x"]:
        # What the columns are: arrays print one column per element.
        print("# tick " + " ".join(shown), flush=True)
    printed = 0
    last_check = time.monotonic()
    while args.samples == 0 or printed < args.samples:
        sample = subscriber.receive()
        if sample is None:
            now = time.monotonic()
            if now - last_check > 0.2:
                last_check = now
                if not still_running(args.run_dir, run["supervisor_pid"]):
                    break
            time.sleep(0.001)
            continue
        p = sample.payload().contents
        line = " ".join([str(p.header.tick)] + [value(getattr(p, f)) for f in shown])
        sample.delete()
        print(line, flush=True)
        printed += 1


if __name__ == "__main__":
    main()
