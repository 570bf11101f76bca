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

from dataclasses import dataclass, field
import struct

import numpy as np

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
