#!/usr/bin/env python3
"""A PLC written with pymodbus (an independent Modbus implementation) against a live pickcelld.

Checks the status block, refused writes (exception 02), an unknown job, and two locate-and-pick
cycles whose setpoints must match one of the --truth poses (x,y,z mm, roll,pitch,yaw deg).
Exits 0 when every check passes, 1 with a FAIL line otherwise.
"""
import argparse
import math
import struct
import sys
import time

from pymodbus.client import ModbusTcpClient


def float_words(value):
    return list(struct.unpack(">HH", struct.pack(">f", value)))


def words_float(words):
    return struct.unpack(">f", struct.pack(">HH", words[0], words[1]))[0]


def check(condition, message):
    if not condition:
        print("FAIL: " + message)
        sys.exit(1)


def rotation(roll, pitch, yaw):
    """R = Rz(yaw) Ry(pitch) Rx(roll), angles in degrees, as a 3x3 list."""
    r, p, y = (math.radians(a) for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def angle_between(a, b):
    """Rotation angle of a^T b in degrees."""
    trace = sum(a[k][i] * b[k][i] for i in range(3) for k in range(3))
    return math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1.0) / 2.0))))


def wait_ready(client):
    deadline = time.monotonic() + 20.0
    while True:
        status = client.read_holding_registers(0, 9, slave=1)
        if not status.isError() and status.registers[2] == 1:
            return status.registers
        check(time.monotonic() < deadline, "service not ready: %s" % status)
        time.sleep(0.05)


def request(client, job):
    # 65535 wraps to 1: 0 is never a request
    request_id = client.read_holding_registers(214, 1, slave=1).registers[0] % 0xFFFF + 1
    words = [1, job]
    for value in [400.0, 0.0, 500.0, 180.0, 0.0, 0.0]:
        words += float_words(value)
    words.append(request_id)
    check(not client.write_registers(200, words, slave=1).isError(), "request write")
    deadline = time.monotonic() + 10.0
    while True:
        result = client.read_holding_registers(100, 19, slave=1)
        check(not result.isError(), "result read failed: %s" % result)
        if result.registers[0] == request_id:
            return result.registers
        check(time.monotonic() < deadline, "no response to request %d" % request_id)
        time.sleep(0.005)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--truth", action="append", default=[])
    parser.add_argument("--tol-mm", type=float, default=0.2)
    parser.add_argument("--tol-deg", type=float, default=0.02)
    args = parser.parse_args()
    truths = [[float(v) for v in t.split(",")] for t in args.truth]
    check(truths, "no --truth given")

    client = ModbusTcpClient("127.0.0.1", port=args.port, timeout=2)
    deadline = time.monotonic() + 20.0
    while not client.connect():
        check(time.monotonic() < deadline, "cannot connect to port %d" % args.port)
        time.sleep(0.1)
    status = wait_ready(client)
    check(status[0] == 3, "map_version %d, expected 3" % status[0])
    check(status[5] == 0 and status[6] == 0, "encoding/word order %d/%d" % (status[5], status[6]))

    for address in (0, 2, 104):
        response = client.write_register(address, 5, slave=1)
        check(response.isError() and getattr(response, "exception_code", None) == 2,
              "FC06 to read-only %d: %s" % (address, response))
    check(client.read_holding_registers(2, 1, slave=1).registers[0] == 1, "state changed")

    regs = request(client, 99)
    check(regs[1] == 3, "unknown job answered %d, expected 3" % regs[1])

    for _ in range(2):
        regs = request(client, 1)
        check(regs[1] == 0, "result_code %d" % regs[1])
        setpoint = [words_float(regs[4 + 2 * i:6 + 2 * i]) for i in range(6)]
        best = min(truths, key=lambda t: math.dist(t[:3], setpoint[:3]))
        dist = math.dist(best[:3], setpoint[:3])
        angle = angle_between(rotation(*best[3:]), rotation(*setpoint[3:]))
        print("setpoint %s truth %s: %.4f mm %.4f deg" %
              (["%.3f" % v for v in setpoint], ["%.3f" % v for v in best], dist, angle))
        check(dist < args.tol_mm, "position error %.4f mm" % dist)
        check(angle < args.tol_deg, "rotation error %.4f deg" % angle)
    client.close()
    print("pymodbus: all checks passed")


if __name__ == "__main__":
    main()
