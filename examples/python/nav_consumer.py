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
import collections
import ctypes
import json
import math
import sys

import iceoryx2 as iox2

PROTOCOL_VERSION = 2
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


def nap(node, ms):
    """Waits up to `ms` on the node; True once a termination was requested (Ctrl-C, SIGTERM).
    iceoryx2's signal handler ends a wait early on any signal, with NodeWaitFailure: `Interrupt`
    for SIGCONT (`fg` after Ctrl-Z), SIGUSR1 or the first wait after a Ctrl-C, then
    `TerminationRequest` from the next wait on. Only the latter stops the consumer."""
    try:
        node.wait(iox2.Duration.from_millis(ms))
    except iox2.NodeWaitFailure as e:
        return "TerminationRequest" in str(e)
    return False


def subscribe(node, run, topic, payload, port_name=None):
    """Opens the topic once it has a publisher (a subscriber created before would miss the
    publisher's first samples) and subscribes; `open`, not `open_or_create`: the run creates its
    services. Every iceoryx2 sample is a block of protocol samples (a slice: up to 32 as fast as
    possible, one in real time); 128 blocks is the largest buffer a run's topics allow. Returns
    (service, subscriber)."""
    name = iox2.ServiceName.new(f"strapsim/v{PROTOCOL_VERSION}/{run}/{topic}")
    while True:
        try:
            service = node.service_builder(name).publish_subscribe(iox2.Slice[payload]).open()
            if service.dynamic_config.number_of_publishers > 0:
                builder = service.subscriber_builder().buffer_size(128)
                if port_name:
                    builder = builder.name(iox2.PortName.new(port_name))
                return service, builder.create()
        except iox2.PublishSubscribeOpenError:
            pass
        if nap(node, 10):
            raise SystemExit(130)


BLOCK = 32  # samples per block at most


def elements(block, cls):
    """The protocol samples of a received block. The iceoryx2 0.10 Python binding reports a
    received slice's length in bytes; a block holds at most BLOCK samples and every sample is
    larger than that, so a length above BLOCK is a byte count."""
    samples = block.payload()
    n = samples.number_of_elements
    count = n if n <= BLOCK else n // ctypes.sizeof(cls)
    return [samples[i] for i in range(count)]


def radii(lat):
    a, f = 6378137.0, 1.0 / 298.257223563
    e2 = f * (2 - f)
    w = 1 - e2 * math.sin(lat) ** 2
    return a * (1 - e2) / w ** 1.5, a / math.sqrt(w)


def follow(run, every, lossless):
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    print(f"waiting for run {run}", flush=True)
    # A port named `lossless/...` asks the run for lossless delivery (the chain waits for this
    # consumer, up to its stall limit); any other name makes it a tap.
    port = "lossless/nav_consumer" if lossless else None
    _, truth_sub = subscribe(node, run, "truth", TruthSample, port)
    nav_service, nav_sub = subscribe(node, run, "nav", NavSample, port)
    truth_at, truth_times, waiting = {}, collections.deque(), {}
    count = {"next": None, "n": 0, "lost": 0, "gaps": 0}

    def report(t_ns, nav_pos, truth):
        r_m, r_n = radii(truth[0])
        north = (nav_pos[0] - truth[0]) * (r_m + truth[2])
        east = (nav_pos[1] - truth[1]) * (r_n + truth[2]) * math.cos(truth[0])
        print(f"t = {t_ns / 1e9:9.3f} s  horizontal error {math.hypot(north, east):.3e} m  "
              f"vertical {nav_pos[2] - truth[2]:.3e} m", flush=True)

    def on_truth(t):
        if not t.header.flags & END_OF_STREAM:
            key, pos = t.header.sim_time_ns, (t.state.lat_rad, t.state.lon_rad, t.state.alt_m)
            if key in waiting:
                report(key, waiting.pop(key), pos)
            else:
                truth_at[key] = pos
                truth_times.append(key)

    def on_nav(nav):
        """Checks the sequence and reports every `every`-th sample; True at the end of the stream."""
        h = nav.header
        if count["next"] is None:
            print(f"joined at seq {h.seq}", flush=True)
        elif h.seq > count["next"]:
            print(f"lost {h.seq - count['next']} samples at seq {count['next']}..{h.seq}", flush=True)
            count["lost"] += h.seq - count["next"]
            count["gaps"] += 1
        count["next"] = h.seq + 1
        if h.flags & END_OF_STREAM:
            return True
        count["n"] += 1
        if h.seq % every == 0:
            pos = (nav.state.lat_rad, nav.state.lon_rad, nav.state.alt_m)
            truth = truth_at.pop(h.sim_time_ns, None)
            if truth is not None:
                report(h.sim_time_ns, pos, truth)
            else:
                waiting[h.sim_time_ns] = pos  # its truth sample is still on its way
        while truth_times and truth_times[0] <= h.sim_time_ns:
            truth_at.pop(truth_times.popleft(), None)
        return False

    def totals():
        return f"nav samples: {count['n']}, lost: {count['lost']} in {count['gaps']} gaps"

    while True:
        # A few blocks of each topic in turn: as fast as possible a topic never runs dry, and
        # draining one until empty would starve the other.
        got = 0
        for _ in range(16):
            if (block := truth_sub.receive()) is None:
                break
            for t in elements(block, TruthSample):
                on_truth(t)
            block.delete()
            got += 1
        for _ in range(16):
            if (block := nav_sub.receive()) is None:
                break
            ended = any(on_nav(n) for n in elements(block, NavSample))
            block.delete()
            got += 1
            if ended:
                print(totals())
                return 0
        if got:
            continue
        if nap(node, 1):
            print(totals() + " (interrupted)")
            return 130
        if nav_service.dynamic_config.number_of_publishers == 0 and not nav_sub.has_samples():
            # A tap that fell behind may lose the end-of-stream marker too.
            print(totals() + " (the end of the stream was lost)")
            return 0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", nargs="?", help="the run to follow (strapsim run --name RUN)")
    p.add_argument("--every", type=int, default=1000, help="print every N-th nav sample")
    p.add_argument("--lossless", action="store_true", help="ask for lossless delivery (port lossless/nav_consumer)")
    p.add_argument("--check-layout", metavar="FILE", help="compare with `strapsim protocol --describe --json`")
    a = p.parse_args()
    if a.check_layout:
        return check_layout(a.check_layout)
    if not a.run:
        p.error("give a run name (or --check-layout FILE)")
    return follow(a.run, a.every, a.lossless)


if __name__ == "__main__":
    sys.exit(main())
