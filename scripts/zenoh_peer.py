#!/usr/bin/env python3
"""An independent zenoh peer that watches a vehicle through its front bridge.

    pip install eclipse-zenoh
    auv-stack run --split --realtime 20 --link tcp/127.0.0.1:7447 &
    python3 scripts/zenoh_peer.py tcp/127.0.0.1:7447 [SECONDS]

Connects only to the named endpoint (multicast scouting and gossip off, no listener), reads
the stack's frames (shared_types::wire: magic "AUVZ", wire version, topic code, layout hash,
then the message's #[repr(C)] bytes), prints every mission_progress and a count per key.
It does not check MACs (it has no key): what it prints is what the wire says.
"""
import json
import struct
import sys
import time

import zenoh

TOPICS = ["route", "local_path", "path_ack", "mission_progress", "obstacle_snapshot", "vehicle_state"]
PREFIX = 16
HEADER = 72  # MAC (32) + seq, publish_ns, sim_time_s, run_id, publisher_id


def main():
    endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 30.0
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    counts = {}

    def on_sample(sample):
        key = str(sample.key_expr)
        data = bytes(sample.payload.to_bytes())
        counts[key] = counts.get(key, 0) + 1
        if len(data) < PREFIX or data[:4] != b"AUVZ":
            print(f"{key}: not a stack frame ({len(data)} bytes)")
            return
        version, code = struct.unpack_from("<HH", data, 4)
        topic = TOPICS[code] if code < len(TOPICS) else f"code {code}"
        if topic == "mission_progress":
            body = PREFIX + HEADER
            status, wp, _prev, route_v, edges = struct.unpack_from("<5I", data, body)
            t_avail, elapsed, weight = struct.unpack_from("<3d", data, body + 32 + 24)
            print(f"{key}: wire v{version} waypoint {wp} edges {edges} route v{route_v} "
                  f"t {elapsed:.1f} s T_available left {t_avail:.1f} s weight {weight:g} status {status}")

    with zenoh.open(conf) as session:
        session.declare_subscriber("auv/*/*", on_sample)
        time.sleep(seconds)
    for key, n in sorted(counts.items()):
        print(f"{n:8d} {key}")


if __name__ == "__main__":
    main()
