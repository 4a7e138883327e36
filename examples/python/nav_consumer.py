#!/usr/bin/env python3
"""A Python consumer of a live strapsim run, on the `iceoryx2` package from PyPI (0.10.0, the
version the strapsim build pins).

    pip install iceoryx2==0.10.0
    strapsim run demo --name flight1 --rate 1000 &
    python3 examples/python/nav_consumer.py flight1

It mirrors the protocol's #[repr(C)] samples with ctypes structures whose `type_name()` is the
exact iceoryx2 type name of the Rust side (`strapsim::NavSample`, ...), subscribes to the run's
`truth` and `nav` topics once they have a publisher, and prints the navigation error as the run
goes. It is a tap: when it falls behind, samples are dropped for it alone (the chain never waits
for it), and it reports each loss as a gap in the sequence numbers. `--check-layout FILE` compares these structures with `strapsim protocol --describe --json`
instead.
"""

import argparse
import ctypes
import json
import math
import sys

import iceoryx2 as iox2

PROTOCOL_VERSION = 1
END_OF_STREAM = 1


class SampleHeader(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("sim_time_ns", ctypes.c_int64),
        ("origin_mono_ns", ctypes.c_uint64),
        ("publish_mono_ns", ctypes.c_uint64),
        ("flags", ctypes.c_uint32),
        ("delay_samples", ctypes.c_uint32),
    ]


class NavState(ctypes.Structure):
    _fields_ = [
        ("lat_rad", ctypes.c_double),
        ("lon_rad", ctypes.c_double),
        ("alt_m", ctypes.c_double),
        ("vel_ned_m_s", ctypes.c_double * 3),
        ("q_nb", ctypes.c_double * 4),
    ]


class ImuSample(ctypes.Structure):
    _fields_ = [
        ("header", SampleHeader),
        ("gyro_rad_s", ctypes.c_double * 3),
        ("accel_m_s2", ctypes.c_double * 3),
        ("temperature_c", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "strapsim::ImuSample"


class TruthSample(ctypes.Structure):
    _fields_ = [("header", SampleHeader), ("state", NavState)]

    @staticmethod
    def type_name() -> str:
        return "strapsim::TruthSample"


class NavSample(ctypes.Structure):
    _fields_ = [("header", SampleHeader), ("state", NavState)]

    @staticmethod
    def type_name() -> str:
        return "strapsim::NavSample"


KIND = {ctypes.c_uint64: "u64", ctypes.c_int64: "i64", ctypes.c_uint32: "u32", ctypes.c_double: "f64"}


def flat_layout(cls, prefix="", base=0):
    """(name, offset, size, kind) of every leaf field, nested names joined with dots."""
    out = []
    for name, ctype in cls._fields_:
        field = getattr(cls, name)
        if isinstance(ctype, type) and issubclass(ctype, ctypes.Structure):
            out += flat_layout(ctype, prefix + name + ".", base + field.offset)
        elif hasattr(ctype, "_length_"):
            out.append((prefix + name, base + field.offset, field.size, f"{KIND[ctype._type_]}[{ctype._length_}]"))
        else:
            out.append((prefix + name, base + field.offset, field.size, KIND[ctype]))
    return out


def check_layout(path):
    described = json.load(open(path))
    if described["protocol_version"] != PROTOCOL_VERSION:
        sys.exit(f"protocol version {described['protocol_version']}, this consumer speaks {PROTOCOL_VERSION}")
    mine = {c.type_name(): c for c in (ImuSample, TruthSample, NavSample)}
    for t in described["types"]:
        cls = mine.get(t["type_name"])
        if cls is None:
            continue  # a payload this consumer does not read (filter_score.py mirrors the aided ones)
        theirs = [(f["name"], f["offset"], f["size"], f["kind"]) for f in t["fields"]]
        if ctypes.sizeof(cls) != t["size"] or ctypes.alignment(cls) != t["align"] or flat_layout(cls) != theirs:
            sys.exit(f"{t['type_name']}: ctypes layout {flat_layout(cls)} (size {ctypes.sizeof(cls)}) "
                     f"differs from strapsim's {theirs} (size {t['size']})")
        print(f"{t['type_name']}: size {t['size']}, {len(theirs)} fields match")


def subscribe(node, run, topic, payload):
    """Opens the topic once it has a publisher (a subscriber created before would miss the
    publisher's first samples) and subscribes; `open`, not `open_or_create`: the run creates its
    services. Returns (service, subscriber)."""
    name = iox2.ServiceName.new(f"strapsim/v{PROTOCOL_VERSION}/{run}/{topic}")
    while True:
        try:
            service = node.service_builder(name).publish_subscribe(payload).open()
            if service.dynamic_config.number_of_publishers > 0:
                return service, service.subscriber_builder().buffer_size(1024).create()
        except iox2.PublishSubscribeOpenError:
            pass
        node.wait(iox2.Duration.from_millis(10))


def radii(lat):
    a, f = 6378137.0, 1.0 / 298.257223563
    e2 = f * (2 - f)
    w = 1 - e2 * math.sin(lat) ** 2
    return a * (1 - e2) / w ** 1.5, a / math.sqrt(w)


def follow(run, every):
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    print(f"waiting for run {run}", flush=True)
    _, truth_sub = subscribe(node, run, "truth", TruthSample)
    nav_service, nav_sub = subscribe(node, run, "nav", NavSample)
    truth_at, waiting, next_seq, n, lost, gaps = {}, {}, None, 0, 0, 0

    def report(t_ns, nav_pos, truth):
        r_m, r_n = radii(truth[0])
        north = (nav_pos[0] - truth[0]) * (r_m + truth[2])
        east = (nav_pos[1] - truth[1]) * (r_n + truth[2]) * math.cos(truth[0])
        print(f"t = {t_ns / 1e9:9.3f} s  horizontal error {math.hypot(north, east):.3e} m  "
              f"vertical {nav_pos[2] - truth[2]:.3e} m", flush=True)

    while True:
        node.wait(iox2.Duration.from_millis(1))
        while (s := truth_sub.receive()) is not None:
            t = s.payload().contents
            if not t.header.flags & END_OF_STREAM:
                key, pos = t.header.sim_time_ns, (t.state.lat_rad, t.state.lon_rad, t.state.alt_m)
                if key in waiting:
                    report(key, waiting.pop(key), pos)
                else:
                    truth_at[key] = pos
            s.delete()
        while (s := nav_sub.receive()) is not None:
            nav = s.payload().contents
            h = nav.header
            if next_seq is None:
                print(f"joined at seq {h.seq}", flush=True)
            elif h.seq > next_seq:
                print(f"lost {h.seq - next_seq} samples at seq {next_seq}..{h.seq}", flush=True)
                lost, gaps = lost + h.seq - next_seq, gaps + 1
            next_seq = h.seq + 1
            if h.flags & END_OF_STREAM:
                s.delete()
                print(f"nav samples: {n}, lost: {lost} in {gaps} gaps")
                return 0
            n += 1
            if h.seq % every == 0:
                pos = (nav.state.lat_rad, nav.state.lon_rad, nav.state.alt_m)
                truth = truth_at.pop(h.sim_time_ns, None)
                if truth is not None:
                    report(h.sim_time_ns, pos, truth)
                else:
                    waiting[h.sim_time_ns] = pos  # its truth sample is still on its way
            s.delete()
            for k in [k for k in truth_at if k <= h.sim_time_ns]:
                del truth_at[k]
        if nav_service.dynamic_config.number_of_publishers == 0 and not nav_sub.has_samples():
            print("the run's ins left without an end of stream", file=sys.stderr)
            return 1


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", nargs="?", help="the run to follow (strapsim run --name RUN)")
    p.add_argument("--every", type=int, default=1000, help="print every N-th nav sample")
    p.add_argument("--check-layout", metavar="FILE", help="compare with `strapsim protocol --describe --json`")
    a = p.parse_args()
    if a.check_layout:
        return check_layout(a.check_layout)
    if not a.run:
        p.error("give a run name (or --check-layout FILE)")
    return follow(a.run, a.every)


if __name__ == "__main__":
    sys.exit(main())
