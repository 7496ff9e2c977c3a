"""The bus the CANopen checks run on, independent of the transport:
VSA_CAN_BUS=loop:NAME (host, user-space loopback, loopbus.py) or an interface
name such as vcan0 (python-can socketcan, in the HIL VM). make_bus(spec)
returns a python-can bus; spec defaults to the environment variable."""
import os

import can

from loopbus import LoopBus


def bus_spec(default):
    """The CAN spec of the checks: $VSA_CAN_BUS, else `default`."""
    return os.environ.get("VSA_CAN_BUS") or default


def make_bus(spec):
    """A python-can bus for 'loop:NAME' or a SocketCAN interface name."""
    if spec.startswith("loop:"):
        return LoopBus(spec[5:])
    return can.Bus(interface="socketcan", channel=spec)
