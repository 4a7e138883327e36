#!/usr/bin/env python3
"""A remote consumer of a strapsim run over Zenoh, on the `eclipse-zenoh` package from PyPI
(1.10.2, the version of the strapsim build's `zenoh` crate).

    pip install eclipse-zenoh==1.10.2 iceoryx2==0.10.0
    strapsim run demo --name flight1 --bridge nav,imu/raw --listen tcp/127.0.0.1:7447 &
    python3 examples/python/zenoh_consumer.py flight1 --topics nav,imu/raw --connect tcp/127.0.0.1:7447

`strapsim bridge` (or `run --bridge`) puts every sample of a topic on the key
`strapsim/v1/<run>/<topic>` with the encoding `application/octet-stream;<type name>;protocol=2`,
in frames of up to 32 samples back to back, each the exact bytes of the protocol's #[repr(C)]
struct (little endian). This consumer decodes them with the ctypes structures of
`nav_consumer.py` (the local iceoryx2 consumer; imported from beside this file, so `iceoryx2`
must be installed too), checks that the sequence numbers of every topic are contiguous from the
first sample it sees, reports every gap (`lost N samples at seq A..B`), and ends when every
topic's end-of-stream marker has arrived, printing one line per topic. With
`--from-start` a stream must begin at seq 0. The session is a peer with the one explicit
endpoint: multicast scouting and gossip are off, and a connecting peer listens nowhere.
Exit status: 0 if every stream was complete and contiguous, 1 otherwise.
"""

import argparse
import ctypes
import json
import os
import queue
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from nav_consumer import END_OF_STREAM, PROTOCOL_VERSION, ImuSample, NavSample, TruthSample  # noqa: E402

import zenoh  # noqa: E402

KEY_PREFIX = "strapsim/v1"
MIME = "application/octet-stream"
# The payload type of each topic a consumer of this example may ask for.
TOPICS = {
    "truth": TruthSample,
    "imu/ideal": ImuSample,
    "imu/raw": ImuSample,
    "imu/clean": ImuSample,
    "nav": NavSample,
}


def encoding_of(cls):
    return f"{MIME};{cls.type_name()};protocol={PROTOCOL_VERSION}"


def config(connect, listen):
    """A peer with explicit endpoints only: no traffic beyond the link."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(connect))
    conf.insert_json5("listen/endpoints", json.dumps(listen))
    return conf


class Stream:
    """One topic: decoding, sequence check, counts."""

    def __init__(self, topic, from_start):
        self.topic, self.cls = topic, TOPICS[topic]
        self.size = ctypes.sizeof(self.cls)
        self.next = 0 if from_start else None
        self.first = None
        self.received = self.lost = self.gaps = 0
        self.ended = False
        self.errors = []

    def on_frame(self, encoding, data):
        if encoding != encoding_of(self.cls):
            self.errors.append(f"encoding `{encoding}`, expected `{encoding_of(self.cls)}`")
            return
        if not data or len(data) % self.size:
            self.errors.append(f"a frame of {len(data)} bytes is not a whole number of {self.size}-byte samples")
            return
        for offset in range(0, len(data), self.size):
            s = self.cls.from_buffer_copy(data, offset)
            seq = s.header.seq
            if self.first is None:
                self.first = seq
            if self.next is not None and seq != self.next:
                if seq < self.next:
                    self.errors.append(f"seq {seq} after {self.next - 1}")
                    continue
                print(f"{self.topic}: lost {seq - self.next} samples at seq {self.next}..{seq}", flush=True)
                self.lost += seq - self.next
                self.gaps += 1
            self.next = seq + 1
            if s.header.flags & END_OF_STREAM:
                self.ended = True
            else:
                self.received += 1

    def line(self):
        if self.first is None:
            return f"{self.topic}: nothing arrived"
        last = self.next - 1 - (1 if self.ended else 0)
        state = "contiguous" if self.gaps == 0 else f"LOST {self.lost} samples in {self.gaps} gaps"
        end = "end of stream" if self.ended else "no end of stream"
        extra = "".join(f"; {e}" for e in self.errors)
        return f"{self.topic}: {self.received} samples, seq {self.first}..{last}, {state}, {end}{extra}"

    def ok(self):
        return self.ended and self.gaps == 0 and not self.errors


def follow(run, topics, connect, listen, from_start):
    streams = {f"{KEY_PREFIX}/{run}/{t}": Stream(t, from_start) for t in topics}
    # One bounded queue for every key, filled by the subscribers' callbacks: a full queue blocks
    # Zenoh's receiving side, which a lossless bridge (congestion control Block) waits on, so
    # nothing is lost here however slowly this loop runs.
    frames = queue.Queue(maxsize=256)

    def on_sample(sample):
        frames.put((str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes()))

    with zenoh.open(config(connect, listen)) as session:
        subs = [session.declare_subscriber(key, on_sample) for key in streams]
        print(f"subscribed to {', '.join(streams)}", flush=True)
        while not all(s.ended for s in streams.values()):
            key, encoding, data = frames.get()
            streams[key].on_frame(encoding, data)
        for sub in subs:
            sub.undeclare()
    for s in streams.values():
        print(s.line(), flush=True)
    return 0 if all(s.ok() for s in streams.values()) else 1


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="the run whose keys to follow (strapsim/v1/RUN/TOPIC)")
    p.add_argument("--topics", default="nav", help=f"comma separated, of {', '.join(TOPICS)}")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--connect", metavar="ENDPOINT", help="tcp/HOST:PORT of the bridge's --listen")
    g.add_argument("--listen", metavar="ENDPOINT", help="tcp/HOST:PORT for the bridge's --connect")
    p.add_argument("--from-start", action="store_true", help="every stream must begin at seq 0")
    a = p.parse_args()
    topics = [t for t in a.topics.split(",") if t]
    unknown = [t for t in topics if t not in TOPICS]
    if unknown or not topics:
        p.error(f"--topics: unknown topic(s) {', '.join(unknown)} (this example reads {', '.join(TOPICS)})")
    for ep in filter(None, [a.connect, a.listen]):
        if not ep.startswith("tcp/"):
            p.error(f"endpoint `{ep}`: expected tcp/HOST:PORT")
    return follow(a.run, topics, [a.connect] if a.connect else [], [a.listen] if a.listen else [], a.from_start)


if __name__ == "__main__":
    sys.exit(main())
