#!/usr/bin/env python3
"""Drives the pickcell Modbus/TCP server with pymodbus, an independent client implementation.

Run by test_pymodbus.cpp against a live server whose cycle answers locate-and-pick with the robot
pose shifted by +100 mm in x. Exits 0 when every check passes, 1 with a FAIL line otherwise.
"""
import argparse
import struct
import sys
import time

from pymodbus.client import ModbusTcpClient


def float_words(value):
    """IEEE float32, ABCD: high word first."""
    return list(struct.unpack(">HH", struct.pack(">f", value)))


def words_float(words):
    return struct.unpack(">f", struct.pack(">HH", words[0], words[1]))[0]


def check(condition, message):
    if not condition:
        print("FAIL: " + message)
        sys.exit(1)


def expect_exception(response, code, what):
    check(response.isError(), what + ": expected an exception, got " + str(response))
    check(getattr(response, "exception_code", None) == code,
          what + ": expected exception %d, got %s" % (code, response))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--port", type=int, required=True)
    args = parser.parse_args()

    client = ModbusTcpClient("127.0.0.1", port=args.port, timeout=2)
    check(client.connect(), "cannot connect to port %d" % args.port)

    status = client.read_holding_registers(0, 9, slave=1)
    check(not status.isError(), "status read failed: %s" % status)
    check(status.registers[0] == 3, "map_version %d, expected 3" % status.registers[0])
    check(status.registers[2] == 1, "state %d, expected 1 ready" % status.registers[2])

    expect_exception(client.write_register(2, 5, slave=1), 2, "FC06 to state")
    expect_exception(client.read_holding_registers(9, 1, slave=1), 2, "FC03 of unmapped 9")
    expect_exception(client.write_registers(110, [0] * 100, slave=1), 2, "FC16 over 110..209")
    # More registers than one FC16 may carry: exception 03, and the connection stays.
    expect_exception(client.write_registers(200, [0] * 124, slave=1), 3, "FC16 of 124 registers")
    expect_exception(client.read_holding_registers(0, 126, slave=1), 3, "FC03 of 126 registers")
    job = client.read_holding_registers(201, 1, slave=1)
    check(not job.isError() and job.registers[0] == 0, "refused FC16 changed job: %s" % job)

    request_id = client.read_holding_registers(214, 1, slave=1).registers[0]
    for _ in range(2):
        request_id = request_id % 0xFFFF + 1  # 65535 wraps to 1: 0 is never a request
        pose = [400.0, -100.0, 300.0, 180.0, 0.0, 90.0]
        words = [1, 42]
        for value in pose:
            words += float_words(value)
        check(not client.write_registers(200, words, slave=1).isError(), "request block write")
        check(not client.write_register(214, request_id, slave=1).isError(), "request_id write")
        deadline = time.monotonic() + 5.0
        while True:
            result = client.read_holding_registers(100, 19, slave=1)
            check(not result.isError(), "result read failed: %s" % result)
            regs = result.registers
            if regs[0] == request_id:
                break
            check(time.monotonic() < deadline, "no response to request %d" % request_id)
            time.sleep(0.005)
        check(regs[1] == 0, "result_code %d" % regs[1])
        check(regs[2] == 1 and regs[3] == 42, "echo command/job %d/%d" % (regs[2], regs[3]))
        setpoint = [words_float(regs[4 + 2 * i:6 + 2 * i]) for i in range(6)]
        expected = [500.0, -100.0, 300.0, 180.0, 0.0, 90.0]
        for i, (got, want) in enumerate(zip(setpoint, expected)):
            if i == 3:
                got, want = abs(got), abs(want)  # roll +-180 is the same rotation
            check(abs(got - want) < 1e-3, "setpoint[%d] = %f, expected %f" % (i, got, want))
    client.close()
    print("pymodbus: all checks passed")


if __name__ == "__main__":
    main()
