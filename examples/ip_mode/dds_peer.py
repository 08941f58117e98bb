"""A Cyclone DDS publisher or subscriber for IP mode (run it inside a robot's namespace).

    commserver net exec r2 -- python examples/ip_mode/dds_peer.py sub
    commserver net exec r1 -- python examples/ip_mode/dds_peer.py pub

Plain DDS, nothing commserver-specific: the two discover each other by SPDP multicast
(239.255.0.1) over the emulated radio.  The publisher prints ``matched`` once it sees
the subscriber, then reads commands on stdin: ``go PHASE COUNT`` publishes COUNT
samples 2 ms apart, then 50 end-of-phase markers (so one gets through a lossy radio),
and prints ``done PHASE SECONDS``.  The subscriber prints ``phase PHASE RECEIVED`` at
the first marker of each phase.  Samples are best-effort: a lost one stays lost.
"""

# No `from __future__ import annotations`: the IDL layer reads the field types at run time.
import os
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

# tun0 is the namespace's only interface but loopback; Cyclone treats a point-to-point
# link as having no multicast unless told.
CONFIG = (
    "<CycloneDDS><Domain><General><Interfaces>"
    '<NetworkInterface name="tun0" multicast="true"/>'
    "</Interfaces><AllowMulticast>true</AllowMulticast></General></Domain></CycloneDDS>"
)
MARKERS = 50
QOS = Qos(Policy.Reliability.BestEffort, Policy.History.KeepAll)


@dataclass
class Sample(IdlStruct, typename="commserver.Sample"):
    phase: int32
    seq: int32  # -1: the end-of-phase marker


def publish() -> None:
    participant = DomainParticipant()
    writer = DataWriter(participant, Topic(participant, "ip_mode", Sample), qos=QOS)
    while not writer.get_matched_subscriptions():
        time.sleep(0.05)  # discovery has no blocking call in the Python binding
    print("matched", flush=True)
    for line in sys.stdin:
        _, phase, count = line.split()
        start = time.monotonic()
        for seq in range(int(count)):
            writer.write(Sample(int(phase), seq))
            time.sleep(0.002)
        seconds = time.monotonic() - start
        for _ in range(MARKERS):
            writer.write(Sample(int(phase), -1))
            time.sleep(0.002)
        print(f"done {phase} {seconds:.3f}", flush=True)


def subscribe() -> None:
    participant = DomainParticipant()
    reader = DataReader(participant, Topic(participant, "ip_mode", Sample), qos=QOS)
    counts: dict[int, int] = {}
    reported: set[int] = set()
    for sample in reader.take_iter(timeout=duration(seconds=60)):
        if sample.seq >= 0:
            counts[sample.phase] = counts.get(sample.phase, 0) + 1
        elif sample.phase not in reported:
            reported.add(sample.phase)
            print(f"phase {sample.phase} {counts.get(sample.phase, 0)}", flush=True)


if __name__ == "__main__":
    os.environ.setdefault("CYCLONEDDS_URI", CONFIG)
    publish() if sys.argv[1:] == ["pub"] else subscribe()
