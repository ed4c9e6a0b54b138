#!/usr/bin/env python3
"""A commissioning PLC written with pymodbus (an independent Modbus implementation).

Driven line by line by tests/integration/test_commissioning.cpp: it reads one command per line
on stdin and answers each with exactly one line on stdout, `key=value` pairs separated by spaces
(`error=...` when the daemon could not be reached or answered with an exception). Commands:

  status                      state, fault_code, heartbeat, map_version, request_id
  comm                        the commissioning block 300..332, decoded
  request CMD JOB [POSE]      one handshake: command, job, robot_* (POSE = 6 values x y z roll
                              pitch yaw in mm/deg, "nan" allowed; default a home pose) and a new
                              request_id in one FC16, then polls 100..118 until response_id
                              equals it; prints the result block
  capture_next                reads next_pose_*; with a suggestion (next_pose_index != 65535)
                              captures there (command 2) and answers like `request`, plus
                              index= and pose=; without one answers code=none
  wait_solve SECONDS          polls solve_state (every 20 ms) until 2 (done), watching the
                              heartbeat meanwhile; answers the commissioning block plus
                              waited_ms= and max_beat_gap_ms= (the longest time the heartbeat
                              did not change)
  churn SECONDS               accept_override once, then rollback over and over until SECONDS
                              pass or a request fails; answers ops= (acknowledged operations)
                              and the code of the last one
  quit

The register layout is that of register map version 3 (README, "PLC interface"), float32 ABCD
and xyz_mm_rpy_deg, the shipped simulated cell's settings.
"""
import logging
import struct
import sys
import time

from pymodbus.client import ModbusTcpClient

HOME = [400.0, 0.0, 500.0, 180.0, 0.0, 0.0]
COMMAND_CAPTURE = 2
COMMAND_ROLLBACK = 5
COMMAND_ACCEPT_OVERRIDE = 9


class PlcError(Exception):
    pass


def float_words(value):
    return list(struct.unpack(">HH", struct.pack(">f", value)))


def words_float(words):
    return struct.unpack(">f", struct.pack(">HH", words[0], words[1]))[0]


def number(value):
    """Shortest text that reads back as the same double (and so the same float32)."""
    return repr(float(value))


class Plc:
    def __init__(self, port):
        self.client = ModbusTcpClient("127.0.0.1", port=port, timeout=2, retries=0)
        deadline = time.monotonic() + 60.0
        while not self.client.connect():
            if time.monotonic() > deadline:
                raise PlcError("cannot connect to port %d" % port)
            time.sleep(0.1)

    def read(self, address, count):
        try:
            response = self.client.read_holding_registers(address, count, slave=1)
        except Exception as e:  # pymodbus raises ConnectionException once the peer is gone
            raise PlcError("read %d: %s" % (address, type(e).__name__)) from e
        if response.isError():
            raise PlcError("read %d: %s" % (address, str(response).replace(" ", "_")))
        return response.registers

    def write(self, address, words):
        try:
            response = self.client.write_registers(address, words, slave=1)
        except Exception as e:
            raise PlcError("write %d: %s" % (address, type(e).__name__)) from e
        if response.isError():
            raise PlcError("write %d: %s" % (address, str(response).replace(" ", "_")))

    def status(self):
        s = self.read(0, 9)
        request_id = self.read(214, 1)[0]
        return {"map_version": s[0], "heartbeat": s[1], "state": s[2], "fault_code": s[3],
                "active_request_id": s[4], "request_id": request_id}

    def comm(self):
        c = self.read(300, 33)
        pose = [words_float(c[21 + 2 * i:23 + 2 * i]) for i in range(6)]
        return {"sample_count": c[0], "solve_state": c[1], "solve_count": c[2],
                "verdict": c[3], "outliers": c[4], "used": c[5],
                "rms_px": words_float(c[6:8]), "sigma_mm": words_float(c[8:10]),
                "sigma_deg": words_float(c[10:12]), "predicted_mm": words_float(c[12:14]),
                "source": c[14], "drift_warning": c[15],
                "check_mm": words_float(c[16:18]), "check_deg": words_float(c[18:20]),
                "next_index": c[20], "next_pose": pose}

    def request(self, command, job, pose=None, timeout=30.0):
        pose = HOME if pose is None else pose
        request_id = self.read(214, 1)[0] % 0xFFFF + 1  # 65535 wraps to 1: 0 is no request
        words = [command, job]
        for value in pose:
            words += float_words(value)
        words.append(request_id)
        start = time.monotonic()
        self.write(200, words)
        deadline = start + timeout
        while True:
            r = self.read(100, 19)
            if r[0] == request_id:
                break
            if time.monotonic() > deadline:
                raise PlcError("no answer to request %d" % request_id)
            time.sleep(0.002)
        return {"code": r[1], "command": r[2], "job": r[3], "response_id": r[0],
                "setpoint": [words_float(r[4 + 2 * i:6 + 2 * i]) for i in range(6)],
                "cycle_ms": r[16], "rms_px": words_float(r[17:19]),
                "wait_ms": int(round((time.monotonic() - start) * 1000))}

    def wait_solve(self, seconds):
        start = time.monotonic()
        last_beat = self.read(1, 1)[0]
        last_change = start
        max_gap = 0.0
        while True:
            c = self.comm()
            now = time.monotonic()
            beat = self.read(1, 1)[0]
            if beat != last_beat:
                last_beat, last_change = beat, now
            max_gap = max(max_gap, now - last_change)
            if c["solve_state"] == 2:
                c["waited_ms"] = int(round((now - start) * 1000))
                c["max_beat_gap_ms"] = int(round(max_gap * 1000))
                return c
            if now - start > seconds:
                raise PlcError("solve_state still %d after %g s" % (c["solve_state"], seconds))
            time.sleep(0.02)

    def churn(self, seconds):
        deadline = time.monotonic() + seconds
        ops, code = 0, None
        try:
            result = self.request(COMMAND_ACCEPT_OVERRIDE, 0)
            code = result["code"]
            if code != 0:
                return {"ops": ops, "code": code, "failed": "accept"}
            ops += 1
            while time.monotonic() < deadline:
                result = self.request(COMMAND_ROLLBACK, 0)
                code = result["code"]
                if code != 0:
                    return {"ops": ops, "code": code, "failed": "rollback"}
                ops += 1
        except PlcError as e:
            return {"ops": ops, "code": code, "error": str(e).replace(" ", "_")}
        return {"ops": ops, "code": code}


def line(values):
    parts = []
    for key, value in values.items():
        if isinstance(value, list):
            value = ",".join(number(v) for v in value)
        elif isinstance(value, float):
            value = number(value)
        parts.append("%s=%s" % (key, value))
    return " ".join(parts)


def parse_pose(fields):
    if len(fields) != 6:
        raise ValueError("a pose is 6 values")
    return [float(v) for v in fields]


def handle(plc, words):
    name = words[0]
    if name == "status":
        return plc.status()
    if name == "comm":
        return plc.comm()
    if name == "request":
        pose = parse_pose(words[3:]) if len(words) > 3 else None
        return plc.request(int(words[1]), int(words[2]), pose)
    if name == "capture_next":
        c = plc.comm()
        if c["next_index"] == 0xFFFF:
            return {"code": "none"}
        result = plc.request(COMMAND_CAPTURE, 0, c["next_pose"])
        result["index"] = c["next_index"]
        result["pose"] = c["next_pose"]
        return result
    if name == "wait_solve":
        return plc.wait_solve(float(words[1]))
    if name == "churn":
        return plc.churn(float(words[1]))
    raise ValueError("unknown command " + name)


def main():
    if len(sys.argv) != 3 or sys.argv[1] != "--port":
        print("usage: pymodbus_commission.py --port PORT", file=sys.stderr)
        return 2
    # Connection errors are answered as error=...; pymodbus need not log each retry as well.
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    try:
        plc = Plc(int(sys.argv[2]))
    except PlcError as e:
        print("error=" + str(e).replace(" ", "_"), flush=True)
        return 1
    print("connected=1", flush=True)
    for text in sys.stdin:
        words = text.split()
        if not words:
            continue
        if words[0] == "quit":
            break
        try:
            reply = line(handle(plc, words))
        except PlcError as e:
            reply = "error=" + str(e).replace(" ", "_")
        except (ValueError, IndexError) as e:
            reply = "error=bad_command:" + str(e).replace(" ", "_")
        print(reply, flush=True)
    plc.client.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
