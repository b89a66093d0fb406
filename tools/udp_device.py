#!/usr/bin/env python3
"""Reference client of the tactus UDP haptic device protocol (docs/protocol.md): it plays a 6-DoF device.

Standard library only. It sends `measured` datagrams (measured_cp, measured_cv, buttons) to the engine at a
fixed rate and applies the `servo_cf` wrench it gets back to a simulated handle: a point mass held by a
spring-damper "hand" that follows a scripted motion. Replace `Handle` with your device's driver to plug real
hardware in.

    python3 tools/udp_device.py --engine 127.0.0.1:5555 --motion circle --duration 10

At the end it prints one JSON line: datagrams sent, replies received and dropped, the largest force
received and the last wrench.
"""

import argparse
import json
import math
import socket
import struct
import sys
import time

MAGIC = b"TCTS"
VERSION = 1
KIND_MEASURED = 1
KIND_SERVO_CF = 2
HEADER = struct.Struct("<4sBBHId")  # magic, version, kind, reserved, sequence, timestamp
MEASURED = struct.Struct("<4sBBHId" + "7d" + "6d" + "I")  # 128 bytes
SERVO_CF = struct.Struct("<4sBBHId" + "I" + "6d")  # 72 bytes
assert MEASURED.size == 128 and SERVO_CF.size == 72


def encode_measured(seq, timestamp, position, quaternion, linear, angular, buttons):
    return MEASURED.pack(MAGIC, VERSION, KIND_MEASURED, 0, seq & 0xFFFFFFFF, timestamp,
                         *position, *quaternion, *linear, *angular, buttons)


def decode_servo_cf(data):
    """(seq, timestamp, ack, force, torque) or None when the datagram is not a valid servo_cf."""
    if len(data) != SERVO_CF.size:
        return None
    magic, version, kind, reserved, seq, ts, ack, fx, fy, fz, tx, ty, tz = SERVO_CF.unpack(data)
    if magic != MAGIC or version != VERSION or kind != KIND_SERVO_CF or reserved != 0:
        return None
    values = (ts, fx, fy, fz, tx, ty, tz)
    if any(math.isnan(v) or math.isinf(v) for v in values):
        return None
    return seq, ts, ack, (fx, fy, fz), (tx, ty, tz)


class Handle:
    """A 0.2 kg handle pulled towards a target by a critically damped 400 N/m hand (translation only)."""

    def __init__(self, origin, motion):
        self.origin = origin
        self.motion = motion
        self.x = list(origin)
        self.v = [0.0, 0.0, 0.0]
        self.mass, self.k = 0.2, 400.0
        self.b = 2.0 * math.sqrt(self.k * self.mass)

    def target(self, t):
        ox, oy, oz = self.origin
        if self.motion == "circle":
            return [ox + 0.03 * math.cos(2 * math.pi * 0.5 * t) - 0.03, oy, oz + 0.03 * math.sin(2 * math.pi * 0.5 * t)]
        if self.motion == "push":
            return [ox, oy - min(t, 1.0) * 0.05, oz]
        return [ox, oy, oz]

    def step(self, t, dt, force):
        target = self.target(t)
        for i in range(3):
            a = (self.k * (target[i] - self.x[i]) - self.b * self.v[i] + force[i]) / self.mass
            self.v[i] += a * dt
            self.x[i] += self.v[i] * dt


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--engine", required=True, help="HOST:PORT of the engine's udp device")
    p.add_argument("--bind", default="127.0.0.1:0", help="local HOST:PORT (default 127.0.0.1, any port)")
    p.add_argument("--rate", type=float, default=1000.0, help="datagrams per second (default 1000)")
    p.add_argument("--duration", type=float, default=5.0, help="seconds to run (default 5)")
    p.add_argument("--motion", choices=["hold", "circle", "push"], default="hold")
    p.add_argument("--origin", default="0,0,0", help="handle start position x,y,z in m (device frame)")
    p.add_argument("--max-force", type=float, default=10.0, help="the device saturates forces to this, N")
    args = p.parse_args(argv)

    host, port = args.engine.rsplit(":", 1)
    engine = (host, int(port))
    bhost, bport = args.bind.rsplit(":", 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((bhost, int(bport)))
    sock.setblocking(False)

    handle = Handle([float(c) for c in args.origin.split(",")], args.motion)
    force = [0.0, 0.0, 0.0]
    torque = [0.0, 0.0, 0.0]
    stats = {"sent": 0, "replies": 0, "dropped": 0, "max_force": 0.0, "last_force": force, "last_torque": torque, "last_ack": 0}
    period = 1.0 / args.rate
    start = time.monotonic()
    next_tick = start
    seq = 0
    last_reply_seq = None
    while True:
        now = time.monotonic()
        t = now - start
        if t >= args.duration:
            break
        if now < next_tick:
            time.sleep(min(next_tick - now, 0.0005))
            continue
        next_tick += period
        # Newest reply wins; anything malformed or out of order is dropped.
        while True:
            try:
                data, src = sock.recvfrom(2048)
            except BlockingIOError:
                break
            except OSError:
                break
            msg = decode_servo_cf(data) if src[1] == engine[1] else None
            if msg is None or (last_reply_seq is not None and ((msg[0] - last_reply_seq) & 0xFFFFFFFF) >= 1 << 31):
                stats["dropped"] += 1
                continue
            last_reply_seq = msg[0]
            stats["replies"] += 1
            stats["last_ack"] = msg[2]
            f = list(msg[3])
            norm = math.sqrt(sum(c * c for c in f))
            if norm > args.max_force:
                f = [c * args.max_force / norm for c in f]
            force, torque = f, list(msg[4])
            stats["max_force"] = max(stats["max_force"], norm)
        handle.step(t, period, force)
        seq += 1
        datagram = encode_measured(seq, t, handle.x, (0.0, 0.0, 0.0, 1.0), handle.v, (0.0, 0.0, 0.0), 0)
        try:
            sock.sendto(datagram, engine)
            stats["sent"] += 1
        except OSError:
            pass
    stats["last_force"] = force
    stats["last_torque"] = torque
    print(json.dumps(stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
