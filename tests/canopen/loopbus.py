"""A python-can Bus on the user-space loopback transport loop:NAME
(executor/can/can_loop.c), so python-canopen runs on the host where the
kernel has no SocketCAN. A test double for the transport only: on vcan0 the
same checks use python-can's own socketcan interface (busfactory.py).

Format (can_loop.c): a bus is up to 16 unix datagram sockets in the abstract
namespace, "\\0vsacan/NAME/SS"; a node binds the first free slot and sends each
frame as one 16-byte Linux struct can_frame to every other slot."""
import select
import socket
import struct
import time

import can

_FRAME = struct.Struct("<IB3x8s")
SLOTS = 16
CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_ERR_FLAG = 0x80000000, 0x40000000, 0x20000000


class LoopBus(can.BusABC):
    """python-can bus on loop:NAME (channel = NAME)."""

    def __init__(self, channel, **kwargs):
        super().__init__(channel=channel, **kwargs)
        self.channel_info = "loop:%s" % channel
        self._name = channel
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        for slot in range(SLOTS):
            try:
                self._sock.bind(self._addr(slot))
                self._slot = slot
                break
            except OSError:
                continue
        else:
            raise can.CanInitializationError("loop:%s is full" % channel)
        self._sock.setblocking(False)

    def _addr(self, slot):
        return ("\0vsacan/%s/%02d" % (self._name, slot)).encode()

    def send(self, msg, timeout=None):
        can_id = msg.arbitration_id
        if msg.is_extended_id:
            can_id |= CAN_EFF_FLAG
        if msg.is_remote_frame:
            can_id |= CAN_RTR_FLAG
        pkt = _FRAME.pack(can_id, msg.dlc, bytes(msg.data).ljust(8, b"\0"))
        for s in range(SLOTS):
            if s == self._slot:
                continue
            for _attempt in range(200):
                try:
                    self._sock.sendto(pkt, self._addr(s))
                    break
                except (ConnectionRefusedError, FileNotFoundError):
                    break
                except BlockingIOError:
                    time.sleep(0.0005)   # a full receiver queue: wait as a bus would

    def _recv_internal(self, timeout):
        r, _, _ = select.select([self._sock], [], [], timeout)
        if not r:
            return None, False
        try:
            pkt = self._sock.recv(64)
        except BlockingIOError:
            return None, False
        if len(pkt) != 16:
            return None, False
        can_id, dlc, data = _FRAME.unpack(pkt)
        msg = can.Message(timestamp=time.time(), arbitration_id=can_id & 0x1FFFFFFF,
                          is_extended_id=bool(can_id & CAN_EFF_FLAG), is_remote_frame=bool(can_id & CAN_RTR_FLAG),
                          is_error_frame=bool(can_id & CAN_ERR_FLAG), dlc=min(dlc, 8), data=data[:min(dlc, 8)],
                          channel=self.channel_info)
        return msg, False

    def shutdown(self):
        super().shutdown()
        self._sock.close()
