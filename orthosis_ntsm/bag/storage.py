# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The storage files of a rosbag2 bag, scanned into raw messages per connection.

MCAP files are walked record by record (chunk CRCs checked, zstd and lz4 chunks
decompressed), so a file whose writer was killed is read up to its last complete chunk.
sqlite3 databases are read with the standard library; one with a hot journal or a WAL
file is read from a private copy, so the bag itself is never modified. Used by
:mod:`orthosis_ntsm.bag.reader`; every error is a BagError naming the file.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
import shutil
import sqlite3
import struct
import sys
import tempfile
from typing import Any
from zlib import crc32

from orthosis_ntsm.errors import BagError

MCAP_MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'

_RECORD = struct.Struct('<BQ')
_MESSAGE = struct.Struct('<HIQQ')
_CHUNK = struct.Struct('<QQQI')
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')


@dataclass
class Channel:
    """One topic's connection and (when kept) its raw messages."""

    topic: str
    msgtype: str
    qos: str
    keep: bool
    count: int = 0
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    times: list[int] = field(default_factory=list)
    datas: list[bytes] = field(default_factory=list)

    def finish(self) -> None:
        """Set count and time range from the log times read; drop them if not kept."""
        self.count = len(self.times)
        if self.count:
            self.start_ns, self.end_ns = min(self.times), max(self.times)
        if not self.keep:
            self.times = []


@dataclass
class RawBag:
    """Everything scanned from the storage files of one bag."""

    label: str
    storage: str
    complete: bool = True
    channels: dict[tuple[int, int], Channel] = field(default_factory=dict)
    data_end: bool = False
    sinks: dict[int, tuple[Any, Any]] = field(default_factory=dict)

    def fail(self, problem: str) -> BagError:
        """Return a BagError naming the bag."""
        return BagError(f'{self.label}: {problem}')


def _string(buf: bytes, pos: int) -> tuple[str, int]:
    (size,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + size
    if end > len(buf):
        raise ValueError('string runs past its record')
    return buf[pos + 4:end].decode(), end


def _channel_record(buf: bytes, pos: int, end: int) -> tuple[int, int, str, str, str]:
    """Return id, schema id, topic, encoding and offered QoS of an MCAP channel record."""
    cid, schema_id = struct.unpack_from('<HH', buf, pos)
    topic, pos = _string(buf, pos + 4)
    encoding, pos = _string(buf, pos)
    (size,) = _U32.unpack_from(buf, pos)
    pos += 4
    stop = pos + size
    qos = ''
    while pos < stop:
        key, pos = _string(buf, pos)
        value, pos = _string(buf, pos)
        if key == 'offered_qos_profiles':
            qos = value
    if stop > end:
        raise ValueError('channel metadata runs past its record')
    return cid, schema_id, topic, encoding, qos


def _walk(buf: bytes, start: int, stop: int, raw: RawBag, file_index: int,
          schemas: dict[int, str], wanted: Callable[[str], bool] | None, keep: bool,
          top_level: bool) -> tuple[int, bool]:
    """
    Walk MCAP records in buf[start:stop]; return where it stopped and if a footer came.

    At top level a record cut short by the end of the file ends the walk (an unfinished
    file); inside a chunk it is corruption.
    """
    pos = start
    channels = raw.channels
    sinks = raw.sinks
    unpack_record = _RECORD.unpack_from
    unpack_message = _MESSAGE.unpack_from
    while pos < stop:
        if pos + 9 > stop:
            if top_level:
                return pos, False
            raise ValueError(f'record header cut at offset {pos}')
        opcode, length = unpack_record(buf, pos)
        body = pos + 9
        end = body + length
        if end > stop:
            if top_level:
                return pos, False
            raise ValueError(f'record at offset {pos} runs past its chunk')
        if opcode == 0x05:
            cid, _, log_time, _ = unpack_message(buf, body)
            sink = sinks.get(cid)
            if sink is None:
                raise ValueError(f'message on unknown channel {cid} at offset {pos}')
            sink[0](log_time)
            if sink[1] is not None:
                sink[1](buf[body + 22:end])
        elif opcode == 0x06:
            _chunk(buf, body, end, raw, file_index, schemas, wanted, keep)
        elif opcode == 0x04:
            cid, schema_id, topic, encoding, qos = _channel_record(buf, body, end)
            if encoding != 'cdr':
                raise ValueError(f'channel {topic} has encoding {encoding!r}, not cdr')
            known = channels.get((file_index, cid))
            if known is None:
                channel = Channel(topic, schemas.get(schema_id, ''), qos,
                                  keep and (wanted is None or wanted(topic)))
                channels[(file_index, cid)] = channel
                sinks[cid] = (channel.times.append,
                              channel.datas.append if channel.keep else None)
            elif known.topic != topic:
                raise ValueError(f'channel {cid} redefined as {topic}')
        elif opcode == 0x03:
            (schema_id,) = _U16.unpack_from(buf, body)
            schemas[schema_id], _ = _string(buf, body + 2)
        elif opcode == 0x02:
            if not top_level or buf[end:end + 8] != MCAP_MAGIC:
                raise ValueError('footer without closing magic')
            return end + 8, True
        elif opcode == 0x0F and top_level:
            raw.data_end = True  # the summary follows: a missing footer means truncation
        pos = end
    return pos, False


def _chunk(buf: bytes, body: int, end: int, raw: RawBag, file_index: int,
           schemas: dict[int, str], wanted: Callable[[str], bool] | None, keep: bool) -> None:
    """Check and walk one MCAP chunk record."""
    _, _, size, crc = _CHUNK.unpack_from(buf, body)
    compression, pos = _string(buf, body + 28)
    (length,) = struct.unpack_from('<Q', buf, pos)
    pos += 8
    if pos + length > end:
        raise ValueError('chunk records run past the chunk')
    data = buf[pos:pos + length]
    if compression == 'zstd':
        if sys.version_info >= (3, 14):
            from compression import zstd
        else:
            from backports import zstd
        data = zstd.decompress(data)
    elif compression == 'lz4':
        from lz4.frame import decompress
        data = decompress(data)
    elif compression:
        raise ValueError(f'unsupported chunk compression {compression!r}')
    if len(data) != size:
        raise ValueError('chunk size mismatch')
    if crc and crc32(data) != crc:
        raise ValueError('chunk CRC mismatch')
    _walk(data, 0, len(data), raw, file_index, schemas, wanted, keep, top_level=False)


def scan_mcap(file: Path, label: str, index: int, raw: RawBag,
              wanted: Callable[[str], bool] | None, keep: bool) -> None:
    """Read the messages of one MCAP file, complete or unfinished."""
    try:
        buf = file.read_bytes()
    except OSError as err:
        raise BagError(f'{label}: cannot read ({err})') from None
    if not buf.startswith(MCAP_MAGIC):
        raise BagError(f'{label}: not an MCAP file (bad magic)')
    schemas: dict[int, str] = {}
    raw.data_end = False
    raw.sinks = {}
    try:
        _, footer = _walk(buf, len(MCAP_MAGIC), len(buf), raw, index, schemas, wanted, keep,
                          top_level=True)
    except (ValueError, struct.error, UnicodeDecodeError, OSError) as err:
        raise BagError(f'{label}: corrupt MCAP data ({err})') from None
    except Exception as err:  # noqa: B902 - decompressors raise their own error types
        raise BagError(f'{label}: corrupt MCAP chunk ({type(err).__name__}: {err})') from None
    if not footer and raw.data_end:
        raise BagError(f'{label}: truncated: the MCAP summary section is cut short')
    for (file_index, _), channel in raw.channels.items():
        if file_index == index:
            channel.finish()
    raw.complete = raw.complete and footer


def _sqlite_rows(conn: sqlite3.Connection, label: str, index: int, raw: RawBag,
                 wanted: Callable[[str], bool] | None, keep: bool) -> None:
    """Read topics and messages of an open rosbag2 sqlite3 database."""
    tables = {row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not {'messages', 'topics'} <= tables:
        raise BagError(f'{label}: not a rosbag2 sqlite3 database (no messages/topics table)')
    columns = {row[1] for row in conn.execute('PRAGMA table_info(topics)')}
    qos_column = 'offered_qos_profiles' if 'offered_qos_profiles' in columns else "''"
    for cid, topic, msgtype, fmt, qos in conn.execute(
            f'SELECT id, name, type, serialization_format, {qos_column} FROM topics'):
        if fmt != 'cdr':
            raise BagError(f'{label}: topic {topic} has serialization {fmt!r}, not cdr')
        raw.channels[(index, cid)] = Channel(
            topic, msgtype, qos or '', keep and (wanted is None or wanted(topic)))
    for (cid, count, start, end) in conn.execute(
            'SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages '
            'GROUP BY topic_id'):
        channel = raw.channels.get((index, cid))
        if channel is None:
            raise BagError(f'{label}: messages on unknown topic id {cid}')
        channel.count, channel.start_ns, channel.end_ns = count, start, end
    kept = {cid: ch for (i, cid), ch in raw.channels.items() if i == index and ch.keep}
    if kept:
        ids = ','.join(str(cid) for cid in kept)
        for cid, timestamp, data in conn.execute(
                f'SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({ids}) '
                'ORDER BY timestamp'):
            channel = kept[cid]
            channel.times.append(timestamp)
            channel.datas.append(data)
    if 'metadata' in tables:
        raw.complete = raw.complete and conn.execute(
            'SELECT COUNT(*) FROM metadata').fetchone()[0] > 0


def scan_sqlite(file: Path, label: str, index: int, raw: RawBag,
                wanted: Callable[[str], bool] | None, keep: bool) -> None:
    """Read one sqlite3 database; from a private copy if it has a journal or WAL."""
    sidecars = [Path(f'{file}{tail}') for tail in ('-journal', '-wal')]
    try:
        if any(x.exists() and x.stat().st_size for x in sidecars):
            with tempfile.TemporaryDirectory() as tmp:
                copy = Path(tmp) / file.name
                shutil.copy(file, copy)
                for side in sidecars:
                    if side.exists():
                        shutil.copy(side, Path(tmp) / side.name)
                conn = sqlite3.connect(copy)
                try:
                    _sqlite_rows(conn, label, index, raw, wanted, keep)
                finally:
                    conn.close()
        else:
            conn = sqlite3.connect(f'file:{file}?immutable=1', uri=True)
            try:
                _sqlite_rows(conn, label, index, raw, wanted, keep)
            finally:
                conn.close()
    except sqlite3.Error as err:
        raise BagError(f'{label}: corrupt sqlite3 database ({err})') from None
