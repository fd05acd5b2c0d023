"""The streaming writer: goal positions sent as prebuilt SYNC_WRITE packets, the gait tick's path.

:class:`GoalWriter` keeps one :class:`~gaitrun.driver.syncwrite.SyncWritePacket` per protocol and
rewrites its goal bytes in place; :func:`send_packet` hands a packet that gets no reply to the
port with one ``os.write`` (no input flush, no write select: nothing is awaited); and
:func:`packet_sender` is that for a stream of packets, its look-ups made once. A full output buffer
(a stalled adapter or reader) is waited on in ``poll``, never spun on. Every Python call
on this path costs microseconds per tick (benchmarks/bench_tick.py): add none.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from typing import Callable, Sequence

from gaitrun.driver.bus_errors import AdapterUnplugged, PortStalled
from gaitrun.driver.sdk_link import FINISH_PACKET_S, PORT_ERRORS, SdkLink, log, write_waiting
from gaitrun.driver.servos import ServoSpec, by_protocol
from gaitrun.driver.syncwrite import SyncWritePacket

GOAL_WAIT_S = 0.01  # the longest a goal write waits for a full port (a gait tick passes its period instead)


@dataclass
class WriteStalls:
    """Goal writes that found the port's output buffer full: ``waited`` had to wait for it (the tick
    then ran late), ``dropped`` were not sent at all (the port took none of the packet in time, so
    nothing of it is on the wire; the next tick's goal supersedes it), ``waited_s`` the time spent;
    ``refused_since``: when the current run of dropped packets began (None: the last one went out)."""

    waited: int = 0
    dropped: int = 0
    waited_s: float = 0.0
    refused_since: float | None = None


def send_packet(link: SdkLink, packet: bytes | bytearray, op: str, wait_s: float = GOAL_WAIT_S,
                stalls: WriteStalls | None = None) -> bool:
    """Send one instruction packet that gets no reply (a broadcast sync write): a single
    ``os.write``, without the input flush and the write select the SDK's ``txPacket`` makes
    (no reply is awaited, so there is nothing to flush). True when the port took every byte;
    a full output buffer is waited on, never spun on (:func:`_wait_and_finish`)."""
    with link.lock:
        port = link.require_port(op)
        if log.isEnabledFor(logging.DEBUG):
            log.debug("%s TX %s", link.port_name, bytes(packet).hex(" "))
        try:
            fd = port.fd
            if fd is None:
                return port.ser.write(packet) == len(packet)
            try:
                n = os.write(fd, packet)
            except BlockingIOError:
                n = 0
            return n == len(packet) or _wait_and_finish(link, fd, packet, n, op, wait_s, stalls)
        except PORT_ERRORS as exc:
            raise AdapterUnplugged(link.port_name, op, str(exc)) from None


def _wait_and_finish(link: SdkLink, fd: int, packet: bytes | bytearray, sent: int, op: str, wait_s: float,
                     stalls: WriteStalls | None) -> bool:
    """After the port took ``sent`` bytes of ``packet`` (its output buffer is full): wait in ``poll``
    (:func:`~gaitrun.driver.sdk_link.write_waiting`, never a busy retry) for the rest. None of it taken:
    up to ``wait_s``, then False (the packet is dropped whole: nothing of it is on the wire), and
    PortStalled once the port has taken nothing for FINISH_PACKET_S. A packet begun is finished
    (PortStalled if the port takes no more), never followed by another: the servos would read the
    next packet's bytes as the rest of this one. ``stalls`` counts the wait."""
    t = time.monotonic()
    rest = memoryview(packet)[sent:]
    if sent:
        write_waiting(fd, rest, FINISH_PACKET_S, link.port_name, op)  # all of it, or PortStalled
        ok = True
    else:
        ok = write_waiting(fd, rest, wait_s, link.port_name, op) == len(packet)
    if stalls is None:
        return ok
    now = time.monotonic()
    stalls.waited += 1
    stalls.waited_s += now - t
    if ok:
        stalls.refused_since = None
        return True
    stalls.dropped += 1
    if stalls.refused_since is None:
        stalls.refused_since = t
    elif now - stalls.refused_since >= FINISH_PACKET_S:
        raise PortStalled(link.port_name, op, 0, len(packet), now - stalls.refused_since)
    return False


def packet_sender(link: SdkLink, op: str, wait_s: float = GOAL_WAIT_S,
                  stalls: WriteStalls | None = None) -> Callable[[bytes], bool]:
    """``send(packet) -> bool``: :func:`send_packet` for a stream of packets on the port open
    now, with its look-ups made once: under the lock, one ``os.write`` on the port's file
    descriptor (what :func:`send_packet` does, with fewer Python calls per packet: the tick's
    path). A full port waits as :func:`send_packet` does (:func:`_wait_and_finish`); a port without
    a descriptor, DEBUG logging or a port closed since fall back to :func:`send_packet`."""
    port = link.require_port(op)
    fd = port.fd
    if fd is None or log.isEnabledFor(logging.DEBUG):
        return lambda packet: send_packet(link, packet, op, wait_s, stalls)
    lock, write = link.lock, os.write

    def send(packet: bytes) -> bool:
        with lock:
            if link.port is port:
                try:
                    try:
                        n = write(fd, packet)
                    except BlockingIOError:
                        n = 0
                    return n == len(packet) or _wait_and_finish(link, fd, packet, n, op, wait_s, stalls)
                except PORT_ERRORS as exc:
                    raise AdapterUnplugged(link.port_name, op, str(exc)) from None
        return send_packet(link, packet, op, wait_s, stalls)  # closed since: raises

    return send


class GoalWriter:
    """``writer(ticks) -> bool``: goal ticks (in the order of ``ids``) clipped to each servo's
    angle limits, sent as one SYNC_WRITE per protocol: the packet is built once
    (:class:`~gaitrun.driver.syncwrite.SyncWritePacket`, byte-exact with the SDK's) and each call
    rewrites its goal bytes and checksum/CRC in place and hands it to :func:`send_packet`.
    False when the port did not take the whole packet; AdapterUnplugged when it is gone.
    ``link`` None: a writer that only builds frames (:meth:`frame`). ``wait_s``: how long a write
    waits for a full port before its packet is dropped (a stream's period: the next tick's goal
    supersedes it); ``stalls`` counts those waits."""

    def __init__(self, link: SdkLink | None, specs: Sequence[ServoSpec], wait_s: float = GOAL_WAIT_S) -> None:
        self.link = link
        self.wait_s = wait_s
        self.stalls = WriteStalls()
        self.ids = [s.id for s in specs]
        self.groups = []
        for protocol, group in by_protocol(specs).items():
            item = group[0].model.item("goal_position")
            index = [specs.index(s) for s in group]
            limits = [s.limits_ticks or (0, s.model.max_tick) for s in group]
            packet = SyncWritePacket(protocol, item.address, item.size, [s.id for s in group],
                                     value_limit=max(hi for _, hi in limits) + 1)
            self.groups.append((None if index == list(range(len(specs))) else index, limits, packet))

    def __call__(self, ticks) -> bool:
        """``ticks``: ints (a list, or an integer numpy array), one per servo of ``ids``."""
        ok = True
        link = self.link
        for packet in self._packets(ticks):
            ok = send_packet(link, packet, "goal positions", self.wait_s, self.stalls) and ok
        return ok

    def _packets(self, ticks):
        """Each protocol's packet for ``ticks`` (ints, one per servo of ``ids``: a list or an integer
        numpy array), clipped to the servos' limits (updated in place)."""
        shape = getattr(ticks, "shape", None)  # a numpy array (numpy is not imported for a list's sake)
        if shape is not None:
            if shape != (len(self.ids),):
                raise ValueError(f"expected {len(self.ids)} goal ticks (IDs {self.ids}), got shape {shape}")
            ticks = ticks.astype("int64").tolist()
        elif len(ticks) != len(self.ids):
            raise ValueError(f"expected {len(self.ids)} goal ticks (IDs {self.ids}), got {len(ticks)}")
        for index, limits, packet in self.groups:
            values = ticks if index is None else [ticks[i] for i in index]
            yield packet.set([lo if v < lo else hi if v > hi else v for v, (lo, hi) in zip(values, limits)])

    def frame(self, ticks: Sequence[int]) -> bytes:
        """The bytes one call with ``ticks`` sends (every protocol's packet, clipped the same way), to
        precompute a stream's goal writes: ``sender(frame)`` then sends exactly what ``writer(ticks)`` does."""
        return b"".join(bytes(p) for p in self._packets(ticks))

    def sender(self) -> Callable[[bytes], bool]:
        """``send(frame) -> bool``: a precomputed :meth:`frame` on the port (:func:`packet_sender`)."""
        return packet_sender(self.link, "goal positions", self.wait_s, self.stalls)
