#!/usr/bin/env python3
"""Scores a running navigation filter against the true sensor errors, live, on the `iceoryx2`
package from PyPI (0.10.0, the version the strapsim build pins).

    pip install iceoryx2==0.10.0
    python3 examples/python/filter_score.py flight1 &
    strapsim run aided --name flight1 --realtime --speed 10

It subscribes to the run's `imu/errors` (the error terms the IMU model applied to every
sample) and to the filter's state (`ekf/state`, or --state-topic for a filter of yours that
publishes the same layout), pairs them by simulation time and prints, per filter state, each
bias estimate's error in units of its reported σ; at the end, the share of estimates within
3σ per axis. The truth is the systematic error of the sample (`gyro_error_rad_s`,
`accel_error_m_s2`: bias plus what scale factor and misalignment add, which a bias-only filter
estimates), or the bias terms alone with --against bias. Like every tap it is lossy for itself:
samples it could not take in time are dropped for it alone and counted.
`--check-layout FILE` compares these structures with `strapsim protocol --describe --json`.
"""

import argparse
import ctypes
import json
import sys

import iceoryx2 as iox2

PROTOCOL_VERSION = 2
BLOCK = 32  # samples per block at most
END_OF_STREAM = 1
V3 = ctypes.c_double * 3


class SampleHeader(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("sim_time_ns", ctypes.c_int64),
        ("origin_mono_ns", ctypes.c_uint64),
        ("publish_mono_ns", ctypes.c_uint64),
        ("flags", ctypes.c_uint32),
        ("delay_samples", ctypes.c_uint32),
    ]


def _error_fields():
    out = []
    for triad, unit in (("gyro", "_rad_s"), ("accel", "_m_s2")):
        for part in ("bias", "bias_constant", "bias_temperature", "bias_gauss_markov",
                     "bias_random_walk", "bias_ramp", "scale_factor", "error"):
            # The scale factors carry no unit in their names.
            out.append((f"{triad}_{part}" + ("" if part == "scale_factor" else unit), V3))
    return out


class ImuErrorsSample(ctypes.Structure):
    _fields_ = [("header", SampleHeader)] + _error_fields() + [("temperature_c", ctypes.c_double)]

    @staticmethod
    def type_name() -> str:
        return "strapsim::ImuErrorsSample"


class EkfStateSample(ctypes.Structure):
    _fields_ = [
        ("header", SampleHeader),
        ("valid_time_ns", ctypes.c_int64),
        ("fix_quality", ctypes.c_uint32),
        ("updated", ctypes.c_uint32),
        ("gyro_bias_rad_s", V3),
        ("accel_bias_m_s2", V3),
        ("gnss_error_ned_m", V3),
        ("pos_innovation_ned_m", V3),
        ("vel_innovation_ned_m_s", V3),
        ("nis", ctypes.c_double),
        ("pos_sigma_ned_m", V3),
        ("vel_sigma_ned_m_s", V3),
        ("att_sigma_rad", V3),
        ("gyro_bias_sigma_rad_s", V3),
        ("accel_bias_sigma_m_s2", V3),
        ("gnss_error_sigma_m", V3),
        ("pos_corr", V3),
        ("vel_corr", V3),
        ("att_corr", V3),
    ]

    @staticmethod
    def type_name() -> str:
        return "strapsim::EkfStateSample"


class GnssSample(ctypes.Structure):
    _fields_ = [
        ("header", SampleHeader),
        ("valid_time_ns", ctypes.c_int64),
        ("fix_quality", ctypes.c_uint32),
        ("satellites", ctypes.c_uint32),
        ("content", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("lat_rad", ctypes.c_double),
        ("lon_rad", ctypes.c_double),
        ("alt_m", ctypes.c_double),
        ("vel_ned_m_s", V3),
        ("pos_sigma_ned_m", V3),
        ("vel_sigma_ned_m_s", V3),
    ]

    @staticmethod
    def type_name() -> str:
        return "strapsim::GnssSample"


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
    mine = {c.type_name(): c for c in (ImuErrorsSample, EkfStateSample, GnssSample)}
    for t in described["types"]:
        cls = mine.get(t["type_name"])
        if cls is None:
            continue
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


def subscribe(node, run, topic, payload):
    """Opens the topic once it has a publisher and subscribes (see nav_consumer.py)."""
    name = iox2.ServiceName.new(f"strapsim/v{PROTOCOL_VERSION}/{run}/{topic}")
    while True:
        try:
            service = node.service_builder(name).publish_subscribe(iox2.Slice[payload]).open()
            if service.dynamic_config.number_of_publishers > 0:
                return service, service.subscriber_builder().buffer_size(128).create()
        except iox2.PublishSubscribeOpenError:
            pass
        if nap(node, 10):
            raise SystemExit(130)


def elements(block, cls):
    """The protocol samples of a received block (see nav_consumer.py: the iceoryx2 0.10 Python
    binding reports a received slice's length in bytes)."""
    samples = block.payload()
    n = samples.number_of_elements
    count = n if n <= BLOCK else n // ctypes.sizeof(cls)
    return [samples[i] for i in range(count)]


class Gaps:
    """Counts the samples a tap lost, from the sequence numbers."""

    def __init__(self):
        self.next, self.lost = None, 0

    def see(self, seq):
        if self.next is not None and seq > self.next:
            self.lost += seq - self.next
        self.next = seq + 1


def score(run, state_topic, against, every):
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    print(f"waiting for run {run}", flush=True)
    _, errors_sub = subscribe(node, run, "imu/errors", ImuErrorsSample)
    state_service, state_sub = subscribe(node, run, state_topic, EkfStateSample)
    truth_of = {"error": ("gyro_error_rad_s", "accel_error_m_s2"), "bias": ("gyro_bias_rad_s", "accel_bias_m_s2")}
    g_field, a_field = truth_of[against]
    errors, scored, inside = {}, 0, [0] * 6
    gaps = {"imu/errors": Gaps(), state_topic: Gaps()}
    axes = ["gyro x", "gyro y", "gyro z", "accel x", "accel y", "accel z"]
    unmatched = 0
    while True:
        if nap(node, 1):
            print(f"interrupted after scoring {scored} filter states", file=sys.stderr)
            return 130
        while (s := errors_sub.receive()) is not None:
            for e in elements(s, ImuErrorsSample):
                gaps["imu/errors"].see(e.header.seq)
                if not e.header.flags & END_OF_STREAM:
                    errors[e.header.sim_time_ns] = (list(getattr(e, g_field)), list(getattr(e, a_field)))
            s.delete()
        while (s := state_sub.receive()) is not None:
            for st in elements(s, EkfStateSample):
                h = st.header
                gaps[state_topic].see(h.seq)
                if h.flags & END_OF_STREAM:
                    s.delete()
                    print(f"scored {scored} filter states against imu/errors ({unmatched} without their errors sample); "
                          f"lost: imu/errors {gaps['imu/errors'].lost}, {state_topic} {gaps[state_topic].lost}")
                    for i, name in enumerate(axes):
                        share = 100.0 * inside[i] / scored if scored else 0.0
                        print(f"{name} bias within 3 sigma: {share:.1f} %")
                    return 0 if scored else 1
                truth = errors.get(h.sim_time_ns)
                if truth is None:
                    unmatched += 1
                else:
                    est = list(st.gyro_bias_rad_s) + list(st.accel_bias_m_s2)
                    sig = list(st.gyro_bias_sigma_rad_s) + list(st.accel_bias_sigma_m_s2)
                    tru = truth[0] + truth[1]
                    z = [(est[i] - tru[i]) / sig[i] if sig[i] > 0 else float("inf") for i in range(6)]
                    for i in range(6):
                        inside[i] += abs(z[i]) <= 3.0
                    scored += 1
                    if scored % every == 0:
                        print(f"t = {h.sim_time_ns / 1e9:8.2f} s  bias error / sigma: "
                              + " ".join(f"{v:+.2f}" for v in z), flush=True)
                for k in [k for k in errors if k <= h.sim_time_ns]:
                    del errors[k]
            s.delete()
        if state_service.dynamic_config.number_of_publishers == 0 and not state_sub.has_samples():
            print(f"the run's {state_topic} publisher left without an end of stream", file=sys.stderr)
            return 1


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", nargs="?", help="the run to follow (strapsim run --name RUN)")
    p.add_argument("--state-topic", default="ekf/state", help="the filter's state topic (EkfStateSample)")
    p.add_argument("--against", choices=["error", "bias"], default="error",
                   help="the truth: the sample's systematic error (default) or the bias terms alone")
    p.add_argument("--every", type=int, default=10, help="print every N-th scored state")
    p.add_argument("--check-layout", metavar="FILE", help="compare with `strapsim protocol --describe --json`")
    a = p.parse_args()
    if a.check_layout:
        return check_layout(a.check_layout)
    if not a.run:
        p.error("give a run name (or --check-layout FILE)")
    return score(a.run, a.state_topic, a.against, a.every)


if __name__ == "__main__":
    sys.exit(main())
