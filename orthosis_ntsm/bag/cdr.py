# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Vectorised CDR decoding of the contract's fixed-layout messages with numpy.

ROS 2 serialises messages as little-endian CDR: a 4-byte encapsulation header
(``00 01 00 00``) followed by the payload, aligned relative to the payload start
(primitives of size n sit at payload offsets that are multiples of n).

Messages of one topic that have the same byte length almost always share one layout:
the same frame_id, joint names, labels and array lengths. :func:`parse_layout` walks one
message (the template) and records where its numbers sit and which bytes are structure
(lengths, strings). :func:`matching` then checks every message of the group
against the template's structure bytes and slices the numbers out with numpy. Messages
whose structure differs are reported back, for the caller to decode another way.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field
import math
import struct

import numpy as np
from orthosis_ntsm.core.command import CommandForm

CDR_LE = b'\x00\x01'
"""Encapsulation kind of little-endian plain CDR."""

_U32 = struct.Struct('<I')


class LayoutError(ValueError):
    """A message does not fit the layout its type should have."""


@dataclass
class Layout:
    """Where the values of one serialized message sit, and which bytes are structure."""

    size: int
    structure: list[tuple[int, int]] = field(default_factory=list)
    arrays: dict[str, tuple[int, int]] = field(default_factory=dict)
    stamp: int | None = None
    names: tuple[str, ...] = ()
    labels: tuple[str, ...] = ()


class _Cursor:
    """Walk a little-endian CDR buffer and record the layout of what is read."""

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[:2] != CDR_LE:
            raise LayoutError('not little-endian CDR')
        self.data = data
        self.pos = 4
        self.layout = Layout(size=len(data), structure=[(0, 2)])

    def align(self, size: int) -> None:
        self.pos = 4 + -(-(self.pos - 4) // size) * size

    def need(self, size: int) -> None:
        if self.pos + size > len(self.data):
            raise LayoutError('message shorter than its layout')

    def u32(self) -> int:
        self.align(4)
        self.need(4)
        (value,) = _U32.unpack_from(self.data, self.pos)
        self.layout.structure.append((self.pos, self.pos + 4))
        self.pos += 4
        return value

    def time(self) -> int:
        self.align(4)
        self.need(8)
        offset = self.pos
        self.pos += 8
        return offset

    def string(self) -> str:
        size = self.u32()
        self.need(size)
        raw = self.data[self.pos:self.pos + size]
        if size == 0 or raw[-1:] != b'\x00':
            raise LayoutError('string without terminating NUL')
        self.layout.structure.append((self.pos, self.pos + size))
        self.pos += size
        return raw[:-1].decode('utf-8', errors='replace')

    def strings(self) -> tuple[str, ...]:
        return tuple(self.string() for _ in range(self.u32()))

    def f64s(self) -> tuple[int, int]:
        count = self.u32()
        if count:
            self.align(8)
        self.need(8 * count)
        offset = self.pos
        self.pos += 8 * count
        return offset, count

    def header(self) -> None:
        self.layout.stamp = self.time()
        self.string()

    def finish(self) -> Layout:
        if not 0 <= len(self.data) - self.pos <= 3:
            raise LayoutError('message longer than its layout')
        return self.layout


def _joint_state(cur: _Cursor) -> None:
    cur.header()
    cur.layout.names = cur.strings()
    for name in ('position', 'velocity', 'effort'):
        cur.layout.arrays[name] = cur.f64s()


def _joint_trajectory(cur: _Cursor) -> None:
    cur.header()
    cur.layout.names = cur.strings()
    points = cur.u32()
    if points < 1:
        raise LayoutError('trajectory without points')
    for index in range(points):
        values = {name: cur.f64s() for name in
                  ('position', 'velocity', 'acceleration', 'effort')}
        cur.time()
        if index == 0:
            cur.layout.arrays.update(values)


def _float64(cur: _Cursor) -> None:
    cur.align(8)
    cur.need(8)
    cur.layout.arrays['data'] = (cur.pos, 1)
    cur.pos += 8


def _float64_multi_array(cur: _Cursor) -> None:
    labels = []
    for _ in range(cur.u32()):
        labels.append(cur.string())
        cur.u32()
        cur.u32()
    cur.u32()
    cur.layout.labels = tuple(labels)
    cur.layout.arrays['data'] = cur.f64s()


def _clock(cur: _Cursor) -> None:
    cur.layout.stamp = cur.time()


PARSERS = {
    'sensor_msgs/msg/JointState': _joint_state,
    'trajectory_msgs/msg/JointTrajectory': _joint_trajectory,
    'std_msgs/msg/Float64': _float64,
    'std_msgs/msg/Float64MultiArray': _float64_multi_array,
    'rosgraph_msgs/msg/Clock': _clock,
}
"""Message type -> layout walker, for the types the fast path knows."""


def parse_layout(data: bytes, msgtype: str) -> Layout:
    """Return the layout of one serialized message; raise LayoutError if it does not fit."""
    try:
        walker = PARSERS[msgtype]
    except KeyError:
        raise LayoutError(f'no fast decoder for {msgtype}') from None
    cur = _Cursor(data)
    walker(cur)
    return cur.finish()


def _columns(ranges: list[tuple[int, int]]) -> np.ndarray:
    """Return the byte columns covered by ranges."""
    if not ranges:
        return np.zeros(0, dtype=np.intp)
    return np.concatenate([np.arange(start, end) for start, end in ranges])


def stamps(rows: np.ndarray, offset: int) -> np.ndarray:
    """Return builtin_interfaces/Time at offset of each row as float64 seconds."""
    sec = np.ascontiguousarray(rows[:, offset:offset + 4]).view('<i4')[:, 0]
    nsec = np.ascontiguousarray(rows[:, offset + 4:offset + 8]).view('<u4')[:, 0]
    return sec.astype(np.float64) + nsec.astype(np.float64) * 1e-9


def float64s(rows: np.ndarray, offset: int, count: int) -> np.ndarray:
    """Return count float64 values at offset of each row, shape (n, count)."""
    block = np.ascontiguousarray(rows[:, offset:offset + 8 * count])
    return block.view('<f8').reshape(len(rows), count)


def matching(rows: np.ndarray, template: np.ndarray, layout: Layout) -> np.ndarray:
    """
    Return a mask of the rows (n x size uint8) whose structure bytes equal the template's.

    template is the message (as a uint8 row) the layout was parsed from; the caller
    slices the values of the matching rows with :func:`float64s` and :func:`stamps`.
    """
    if rows.shape[1] != layout.size:
        return np.zeros(len(rows), dtype=bool)
    columns = _columns(layout.structure)
    return np.all(rows[:, columns] == template[columns], axis=1)


def rows_of(datas: list[bytes], size: int) -> np.ndarray:
    """Stack messages of equal size into an (n, size) uint8 array."""
    return np.frombuffer(b''.join(datas), dtype=np.uint8).reshape(len(datas), size)


# -- encoding and decoding one message at a time (the nodes' hot path) ---------------------

HEADER = b'\x00\x01\x00\x00'
"""The 4-byte encapsulation header of little-endian plain CDR."""

_F64 = struct.Struct('<d')
_TIME = struct.Struct('<iI')


def _time_fields(stamp_ns: int) -> tuple[int, int]:
    """Return builtin_interfaces/Time (sec, nanosec) of ``stamp_ns`` (as rclpy's Time)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return sec, nanosec


class _Writer:
    """Lay out one little-endian CDR message, zero padding; record where numbers go."""

    def __init__(self) -> None:
        self.data = bytearray(HEADER)

    def align(self, size: int) -> None:
        self.data += bytes(-(len(self.data) - 4) % size)

    def u32(self, value: int) -> None:
        self.align(4)
        self.data += _U32.pack(value)

    def time(self) -> int:
        self.align(4)
        offset = len(self.data)
        self.data += bytes(8)
        return offset

    def string(self, text: str) -> None:
        raw = text.encode('utf-8') + b'\x00'
        self.u32(len(raw))
        self.data += raw

    def strings(self, texts: tuple[str, ...]) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def f64s(self, count: int) -> tuple[int, struct.Struct]:
        self.u32(count)
        if count:
            self.align(8)
        offset = len(self.data)
        self.data += bytes(8 * count)
        return offset, struct.Struct(f'<{count}d')


def encode_float64(value: float) -> bytes:
    """Return the CDR bytes of a std_msgs/Float64."""
    return HEADER + _F64.pack(value)


def encode_clock(stamp_ns: int) -> bytes:
    """Return the CDR bytes of a rosgraph_msgs/Clock at ``stamp_ns``."""
    return HEADER + _TIME.pack(*_time_fields(stamp_ns))


class Float64ArrayEncoder:
    """std_msgs/Float64MultiArray with fixed labelled dimensions (size 1, stride 1) and count."""

    def __init__(self, labels: tuple[str, ...], count: int) -> None:
        """Lay out the constant part once: the dimensions and the data's length."""
        writer = _Writer()
        writer.u32(len(labels))
        for label in labels:
            writer.string(label)
            writer.u32(1)
            writer.u32(1)
        writer.u32(0)                       # data_offset
        self._offset, self._values = writer.f64s(count)
        self._head = bytes(writer.data[:self._offset])

    def encode(self, values) -> bytes:
        """Return the CDR bytes of the message with ``values`` (``count`` floats)."""
        return self._head + self._values.pack(*values)


class JointStateEncoder:
    """sensor_msgs/JointState of fixed names and array lengths, an empty frame_id."""

    def __init__(self, names: tuple[str, ...], positions: int, velocities: int,
                 efforts: int) -> None:
        """Lay out the message once; the stamp and the numbers are written per message."""
        writer = _Writer()
        self._stamp = writer.time()
        writer.string('')
        writer.strings(tuple(names))
        self._arrays = [writer.f64s(count) for count in (positions, velocities, efforts)]
        self._buffer = writer.data

    def encode(self, stamp_ns: int, position, velocity, effort) -> bytes:
        """Return the CDR bytes of a state stamped ``stamp_ns`` with these arrays."""
        buffer = self._buffer
        _TIME.pack_into(buffer, self._stamp, *_time_fields(stamp_ns))
        for (offset, layout), values in zip(self._arrays, (position, velocity, effort)):
            layout.pack_into(buffer, offset, *values)
        return bytes(buffer)


class SetpointEncoder:
    """trajectory_msgs/JointTrajectory of one point: one position, velocity, acceleration."""

    def __init__(self, joint_names: tuple[str, ...]) -> None:
        """Lay out the message once (empty frame_id and effort, time_from_start 0)."""
        writer = _Writer()
        self._stamp = writer.time()
        writer.string('')
        writer.strings(tuple(joint_names))
        writer.u32(1)
        self._arrays = [writer.f64s(1) for _ in range(3)]
        writer.f64s(0)
        writer.time()
        self._buffer = writer.data

    def encode(self, stamp_ns: int, position: float, velocity: float,
               acceleration: float) -> bytes:
        """Return the CDR bytes of the setpoint stamped ``stamp_ns``."""
        buffer = self._buffer
        _TIME.pack_into(buffer, self._stamp, *_time_fields(stamp_ns))
        for (offset, layout), value in zip(self._arrays, (position, velocity, acceleration)):
            layout.pack_into(buffer, offset, value)
        return bytes(buffer)


class JointStateDecoder:
    """
    Decode serialized sensor_msgs/JointState messages one by one, by a cached layout.

    The first message (and any whose structure differs from the cached one) is walked by
    :func:`parse_layout`; the others only have their structure bytes compared and their
    numbers unpacked. :meth:`decode` returns ``(names, position, velocity, effort,
    stamp_ns)``, or None for a message that is not a well-formed JointState.
    """

    def __init__(self) -> None:
        """Start with no layout."""
        self._size = -1
        self._checks: list[tuple[int, int, bytes]] = []
        self._names: tuple[str, ...] = ()
        self._stamp = 0
        self._arrays: list[tuple[int, struct.Struct]] = []

    def _learn(self, data: bytes) -> bool:
        try:
            layout = parse_layout(data, 'sensor_msgs/msg/JointState')
        except LayoutError:
            return False
        merged: list[list[int]] = []
        for start, end in layout.structure:
            if merged and start <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], end)
            else:
                merged.append([start, end])
        self._checks = [(start, end, bytes(data[start:end])) for start, end in merged]
        self._size = len(data)
        self._names = layout.names
        self._stamp = layout.stamp
        self._arrays = [(offset, struct.Struct(f'<{count}d'))
                        for offset, count in (layout.arrays[name] for name in
                                              ('position', 'velocity', 'effort'))]
        return True

    def decode(self, data: bytes):
        """Return (names, position, velocity, effort, stamp_ns) of one message, or None."""
        known = len(data) == self._size
        if known:
            for start, end, raw in self._checks:
                if data[start:end] != raw:
                    known = False
                    break
        if not known and not self._learn(data):
            return None
        sec, nanosec = _TIME.unpack_from(data, self._stamp)
        (p_offset, p_layout), (v_offset, v_layout), (e_offset, e_layout) = self._arrays
        return (self._names, p_layout.unpack_from(data, p_offset),
                v_layout.unpack_from(data, v_offset), e_layout.unpack_from(data, e_offset),
                sec * 1_000_000_000 + nanosec)


def decode_float64(data: bytes) -> float:
    """Return the value of a serialized std_msgs/Float64 (NaN if it is too short)."""
    if len(data) < 12:
        return math.nan
    return _F64.unpack_from(data, 4)[0]


def decode_float64_array(data: bytes) -> tuple[float, ...] | None:
    """Return the ``data`` of a serialized std_msgs/Float64MultiArray, or None if malformed."""
    try:
        layout = parse_layout(data, 'std_msgs/msg/Float64MultiArray')
    except LayoutError:
        return None
    offset, count = layout.arrays['data']
    return struct.unpack_from(f'<{count}d', data, offset)


class CommandCodec:
    """
    current_command in its form (:class:`CommandForm`) as CDR bytes, both ways.

    ``float64`` is a std_msgs/Float64; ``float64_multi_array`` a std_msgs/Float64MultiArray
    with an empty layout and one entry, as a forward_command_controller takes. The value on
    the wire is the form's (amperes, or N m for ``effort``). :meth:`decode` returns the
    current [A] of a received message: NaN for an array that is not one entry long or a
    message that does not parse (the receiver applies 0 A).
    """

    def __init__(self, form: CommandForm) -> None:
        """Lay out the one-entry array once (its constant head) for ``form``."""
        self.form = form
        self._array = form.message == 'float64_multi_array'
        self._encoder = Float64ArrayEncoder((), 1)
        empty = self._encoder.encode((0.0,))
        self._size = len(empty)
        self._head = empty[:16]   # header, no dimensions, data_offset 0, one entry

    def encode(self, current: float) -> bytes:
        """Return the CDR bytes of the command for ``current`` [A]."""
        value = self.form.to_wire(current)
        return self._encoder.encode((value,)) if self._array else encode_float64(value)

    def decode(self, data: bytes) -> float:
        """Return the current [A] of a serialized command (NaN if it is not one value)."""
        if not self._array:
            return self.form.to_current(decode_float64(data))
        if len(data) == self._size and data[:16] == self._head:   # padding may be anything
            return self.form.to_current(_F64.unpack_from(data, self._size - 8)[0])
        values = decode_float64_array(data)
        return math.nan if values is None else self.form.current_of(values)

    def describe(self, data: bytes) -> str:
        """Return what a refused command carried, for a log line."""
        if not self._array:
            return repr(decode_float64(data))
        values = decode_float64_array(data)
        return 'a malformed array' if values is None else repr(list(values))
