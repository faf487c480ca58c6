"""Recordings cut short or damaged: read what is readable up to the damage.

What ``ros2 bag reindex``, ``mcap recover`` and ``rosbag reindex`` do for their users, done in
memory, without writing a repaired copy: the file is read record by record from its start, an
index is rebuilt from the chunks that read back whole, and rosbags reads the messages through
that index with its own readers (``McapReader.messages``, ``rosbag1.Reader.messages``) and
decodes them with ``AnyReader``. A recovered recording therefore streams in the same order and
through the same decoding as the intact one, up to the damage.

- ROS 2, mcap: the ``mcap`` package's ``StreamReader`` walks the records in sequence. It needs
  no summary or footer (which a recorder writes last) and stops at the first record cut short
  (rosbags' own mcap reader starts from the footer and gives up without one). Each chunk is
  decompressed and checked with rosbags' ``decompress`` (zstd, lz4, CRC) and broken into its
  records with mcap's ``breakup_chunk``; a chunk that fails is left out, its messages counted
  as lost from the message indexes that follow it.
- ROS 2 without ``metadata.yaml`` (rosbag2 writes it when recording ends): the storage files in
  the folder are read directly (rosbags reads a bare ``.mcap`` or ``.db3``), an mcap without
  its summary as above. A damaged sqlite3 file is not recovered.
- ROS 1: rosbags' reader needs the index ``rosbag record`` writes when it stops. Without one
  (never indexed, cut short) or with a damaged chunk, the records are walked from the start with
  rosbags' record-header parser (the bag format has no stream reader in rosbags); the
  connection records and message positions of each chunk that decompresses and parses whole
  become the index.

The unit of recovery is the chunk: one cut short or damaged is left out whole (its messages
interleave in time with its neighbours', so part of it could not be put in order anyway).
"""

from __future__ import annotations

import re
import struct
from collections import Counter, defaultdict
from collections.abc import Sequence
from contextlib import suppress
from dataclasses import dataclass, field, replace
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO

from mcap.exceptions import McapError, RecordLengthLimitExceeded
from mcap.records import Channel as McapChannel
from mcap.records import Chunk as McapChunk
from mcap.records import DataEnd, Message, MessageIndex
from mcap.records import Header as McapHeader
from mcap.records import Schema as McapSchema
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag1,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
)
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1.reader import Chunk as Chunk1
from rosbags.rosbag1.reader import ChunkInfo as ChunkInfo1
from rosbags.rosbag1.reader import Header as Header1
from rosbags.rosbag1.reader import IndexData, RecordType, decompressors, normalize, read_uint32
from rosbags.rosbag1.reader import ReaderError as ReaderError1
from rosbags.rosbag1.reader import read_bytes as read_bytes1
from rosbags.rosbag2 import Reader as Reader2
from rosbags.rosbag2.errors import ReaderError as ReaderError2
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import Channel as RosbagsChannel
from rosbags.rosbag2.storage_mcap import ChunkInfo as McapChunkInfo
from rosbags.rosbag2.storage_mcap import McapReader, Statistics, decompress, get_msgdef
from rosbags.rosbag2.storage_mcap import Schema as RosbagsSchema
from rosbags.typesys.msg import normalize_msgtype

from bags.errors import BagError

__all__ = ["NothingRecoveredError", "RecoveredWarning", "Recovery", "is_damage", "open_recovered"]

_MAX = 2**63 - 1
# what a damaged record or chunk raises while it is parsed or decompressed
DAMAGE = (
    ReaderError1,
    ReaderError2,
    McapError,
    struct.error,
    ValueError,  # also UnicodeDecodeError, mcap's CRCValidationError, lz4's errors
    EOFError,
    OSError,  # bz2: "Invalid data stream"
    KeyError,
    IndexError,
    AssertionError,  # rosbags checks some record layouts with assert
    MemoryError,
)


_OURS = Path(__file__).resolve().parents[1]  # the repository's packages
_PARSERS = (Path(__file__).resolve(),)  # our own record parsers, fed damaged bytes


def is_damage(err: BaseException) -> bool:
    """Whether ``err`` means damaged input: raised inside a reader (rosbags, mcap, a
    decompressor: whatever they raise), or one of ``DAMAGE`` raised by our record parsers here,
    fed the damaged bytes; raised anywhere else in our code it is a bug to show, not a recording
    to recover."""
    tb, last = err.__traceback__, None
    while tb is not None:
        last, tb = tb, tb.tb_next
    if last is None:
        return isinstance(err, DAMAGE)
    where = Path(last.tb_frame.f_code.co_filename).resolve()
    if _OURS not in where.parents or "site-packages" in where.parts:
        return isinstance(err, Exception)  # a library's: its unreadable input
    return where in _PARSERS and isinstance(err, DAMAGE)


class NothingRecoveredError(BagError):
    """A recording is damaged before its first readable message."""


class RecoveredWarning(UserWarning):
    """A recording was read up to its damage, or without its metadata (the text says how)."""


@dataclass(frozen=True)
class Recovery:
    """How much of a damaged recording (or of one without its metadata) was read.

    Attributes:
        reason: what was wrong, e.g. ``cut short in chunk 371``, ``no metadata.yaml``,
            ``chunk 12 unreadable (chunk checksum mismatch)``; several joined by ``; ``.
        messages: messages recovered (all topics).
        seconds: the time they span [s] (recording stamps, first to last).
        total_messages: what the whole recording held, where something says so
            (metadata.yaml, an intact ROS 1 index, message indexes of damaged chunks); None
            when unknown.
        total_seconds: the time the whole recording spans [s]; None when unknown.
        damaged: False when nothing was lost (only the metadata was missing).
        cut_short: the recording stops before its end (messages after the last one recovered
            were lost), so what waited for them at the end is not what the intact one gave.
    """

    reason: str
    messages: int
    seconds: float
    total_messages: int | None = None
    total_seconds: float | None = None
    damaged: bool = True
    cut_short: bool = False

    def describe(self, name: str) -> str:
        """The one-line warning, e.g. ``sample: damaged (cut short in chunk 181): recovered
        1,620 of 2,162 messages, 18.0 s of 24.0 s``."""
        if not self.damaged:
            return f"{name}: {self.reason}: read {self.messages:,} messages, {self.seconds:.1f} s"
        total, total_s = self.total_messages, self.total_seconds
        if total == self.messages:
            n, s = f"all {self.messages:,}", f"{self.seconds:.1f} s"
        else:
            n = f"{self.messages:,}" + (f" of {total:,}" if total is not None else "")
            s = f"{self.seconds:.1f} s" + (f" of {total_s:.1f} s" if total_s is not None else "")
        return f"{name}: damaged ({self.reason}): recovered {n} messages, {s}"

    def as_dict(self) -> dict[str, Any]:
        """For summary.json: messages, seconds, reason, the totals (None where unknown) and
        whether anything was lost."""
        return {
            "messages": self.messages,
            "seconds": round(self.seconds, 3),
            "reason": self.reason,
            "total_messages": self.total_messages,
            "total_seconds": None if self.total_seconds is None else round(self.total_seconds, 3),
            "damaged": self.damaged,
            "cut_short": self.cut_short,
        }


@dataclass
class _Report:
    """What reading one storage file found."""

    problems: list[str] = field(default_factory=list)
    messages: int = 0
    start: int = _MAX
    end: int = 0
    lost: int = 0  # messages known lost (counted in the indexes of damaged chunks)
    complete: bool = True  # nothing was lost uncounted
    stopped: bool = False  # reading stopped at damage before the end of the file
    indexed: tuple[int, int, int] | None = None  # (messages, first, last stamp) the file states

    def add(self, t: int) -> None:
        self.messages += 1
        self.start, self.end = min(self.start, t), max(self.end, t)

    def intact(self, messages: int, start: int, end: int) -> None:
        self.messages, self.start, self.end = messages, start, end
        self.indexed = (messages, start, end)

    @property
    def total(self) -> tuple[int, int, int] | None:
        """(messages, first stamp, last stamp) of the whole file, where known."""
        if self.indexed is not None:
            return self.indexed
        if self.complete and self.messages:
            return (self.messages + self.lost, self.start, self.end)
        return None


def _cut(chunk_no: int, in_chunk: bool, in_index: bool) -> str:
    if in_index:
        return "cut short in its index (after the last chunk)"
    if in_chunk:
        return f"cut short in chunk {chunk_no}"
    return f"cut short after chunk {chunk_no}"


def _short(err: BaseException) -> str:
    text = str(err).strip().rstrip(".") or type(err).__name__
    return text[:1].lower() + text[1:] if text[1:2].islower() else text


class _Damaged:
    """Counting the messages of a damaged chunk from the index records that follow it."""

    def __init__(self, rep: _Report) -> None:
        self.rep, self.pending, self.counted = rep, False, False

    def chunk(self) -> None:
        self.pending, self.counted = True, False

    def index(self, count: int) -> None:
        if self.pending:
            self.rep.lost += count
            self.counted = True

    def other(self) -> None:
        """Any other record, or the end: the damaged chunk's index is over (or never came)."""
        if self.pending and not self.counted:
            self.rep.complete = False
        self.pending = False


# --- ROS 1 -------------------------------------------------------------------------------------


class _Bag1(Reader1):
    """rosbags' ROS 1 reader on an index rebuilt from a sequential scan, when the bag has none
    or ``scan`` is set (a chunk turned out to be damaged)."""

    def __init__(self, path: Path, *, scan: bool) -> None:
        super().__init__(path)
        self.force_scan = scan
        self.report = _Report()

    def open(self) -> None:
        if not self.force_scan:
            try:
                super().open()  # closes itself when it fails
            except DAMAGE:
                self.connections, self.indexes, self.chunk_infos, self.chunks = [], {}, [], {}
            else:
                if self.message_count:
                    self.report.intact(self.message_count, self.start_time, self.end_time - 1)
                return
        self.bio = self.path.open("rb")
        try:
            self._scan(self.bio, self.path.stat().st_size)
        except BaseException:
            with suppress(Exception):
                self.close()
            raise

    def _connection(self, first: Header1, src: BinaryIO) -> Connection:
        """A connection record, in a chunk or in the index (as rosbags' ``read_connection``)."""
        cid = first.get_uint32("conn")
        topic = normalize(first.get_string("topic"))
        data = Header1.read(src)
        latching = data.get_string("latching") if "latching" in data else ""
        return Connection(
            cid,
            topic,
            normalize_msgtype(data.get_string("type")),
            MessageDefinition(MessageDefinitionFormat.MSG, data.get_string("message_definition")),
            data.get_string("md5sum"),
            0,
            ConnectionExtRosbag1(
                data.get_string("callerid") if "callerid" in data else None,
                int(latching) if latching else None,
            ),
            self,
        )

    def _scan(self, bio: BinaryIO, size: int) -> None:
        rep = self.report
        if not re.fullmatch(rb"#ROSBAG V2\.0\n", bio.readline()):
            msg = "not a ROS 1 bag (format 2.0)"
            raise ReaderError1(msg)
        header = Header1.read(bio, RecordType.BAGHEADER)
        read_bytes1(bio, read_uint32(bio))  # padding
        index_pos = header.get_uint64("index_pos")
        if index_pos == 0:
            rep.problems.append("not indexed")
        conns: dict[int, Connection] = {}
        entries: dict[int, list[IndexData]] = defaultdict(list)
        infos: list[tuple[int, int, int]] = []  # (messages, start, end) per chunk info record
        damaged = _Damaged(rep)
        chunk_no = 0
        while (pos := bio.tell()) < size:
            op = None
            try:
                rec = Header1.read(bio)
                op = rec.get_uint8("op")
                datapos = bio.tell() + 4
                data = read_bytes1(bio, read_uint32(bio))
                if op == RecordType.IDXDATA:
                    damaged.index(rec.get_uint32("count"))
                    continue
                damaged.other()
                if op == RecordType.CHUNK:
                    chunk_no += 1
                    try:
                        found = self._chunk(pos, datapos, rec, data, conns)
                    except DAMAGE as err:
                        rep.problems.append(f"chunk {chunk_no} unreadable ({_short(err)})")
                        damaged.chunk()
                        continue
                    for cid, ix in found:
                        entries[cid].append(ix)
                elif op == RecordType.CONNECTION:
                    c = self._connection(rec, BytesIO(struct.pack("<L", len(data)) + data))
                    conns.setdefault(c.id, c)
                elif op == RecordType.CHUNK_INFO:
                    n = sum(count for _, count in struct.iter_unpack("<LL", data))
                    infos.append((n, rec.get_time("start_time"), rec.get_time("end_time")))
            except DAMAGE as err:
                in_index = bool(index_pos) and pos >= index_pos
                if bio.tell() >= size:
                    is_chunk = op == RecordType.CHUNK
                    rep.problems.append(_cut(chunk_no + is_chunk, is_chunk, in_index))
                else:
                    rep.problems.append(f"unreadable from byte {pos:,} ({_short(err)})")
                rep.complete = rep.complete and in_index
                rep.stopped = not in_index
                break
        damaged.other()
        orphans = sum(len(v) for cid, v in entries.items() if cid not in conns)
        if orphans:
            rep.problems.append(f"{orphans:,} messages on connections whose record was lost")
            rep.lost += orphans
        self.connections = sorted(
            (c._replace(msgcount=len(entries.get(c.id, []))) for c in conns.values()),
            key=lambda c: c.id,
        )
        # stable sorts by time, as rosbags sorts the index it reads
        self.indexes = {c.id: sorted(entries.get(c.id, [])) for c in self.connections}
        for ixs in self.indexes.values():
            for ix in ixs:
                rep.add(ix.time)
        if index_pos and infos and len(infos) == header.get_uint32("chunk_count"):
            total = sum(n for n, _, _ in infos)
            if total >= rep.messages:
                spans = [(s, e) for n, s, e in infos if n]
                rep.indexed = (total, min(s for s, _ in spans), max(e for _, e in spans))

    def _chunk(
        self, pos: int, datapos: int, rec: Header1, data: bytes, conns: dict[int, Connection]
    ) -> list[tuple[int, IndexData]]:
        """The message positions in one chunk (raises when any record in it is damaged; the
        connection records read before the damage are kept)."""
        compression = rec.get_string("compression")
        if compression not in decompressors:
            msg = f"compression {compression!r} is not supported"
            raise ReaderError1(msg)
        decompressor = decompressors[compression]
        raw = decompressor(data)
        if len(raw) != rec.get_uint32("size"):
            msg = f"{len(raw)} bytes decompressed, {rec.get_uint32('size')} expected"
            raise ReaderError1(msg)
        sub = BytesIO(raw)
        found: list[tuple[int, IndexData]] = []
        counts: Counter[int] = Counter()
        start, end = _MAX, 0
        while (off := sub.tell()) < len(raw):
            h = Header1.read(sub)
            op = h.get_uint8("op")
            if op == RecordType.CONNECTION:
                c = self._connection(h, sub)
                conns.setdefault(c.id, c)
            elif op == RecordType.MSGDATA:
                t = h.get_time("time")
                read_bytes1(sub, read_uint32(sub))
                cid = h.get_uint32("conn")
                found.append((cid, IndexData(t, pos, off)))
                counts[cid] += 1
                start, end = min(start, t), max(end, t)
            else:
                msg = f"a record of type {op} inside a chunk"
                raise ReaderError1(msg)
        self.chunks[pos] = Chunk1(len(data), datapos, decompressor)
        self.chunk_infos.append(ChunkInfo1(pos, start, end + 1, dict(counts)))
        return found


# --- ROS 2, mcap -------------------------------------------------------------------------------


class _Mcap(McapReader):
    """rosbags' mcap storage reader on a chunk index rebuilt by reading the file in sequence,
    when the summary is missing or ``scan`` is set (a chunk turned out to be damaged)."""

    def __init__(self, path: Path, *, scan: bool) -> None:
        super().__init__(path)
        self.force_scan = scan
        self.report = _Report()
        self.open_error = ""
        self._found: list[tuple[Counter[int], dict[int, tuple[int, int]]]] = []  # per chunk

    def _open(self) -> None:
        if not self.force_scan:
            try:
                super()._open()
            except DAMAGE as err:
                self.open_error = _short(err)
                self.schemas, self.channels, self.chunks = {}, {}, []
                self.connections, self.statistics = [], None
            else:
                md = self.metadata
                if md.message_count:
                    self.report.intact(md.message_count, md.start_time, md.end_time - 1)
                return
        assert self.bio is not None
        self._scan(self.bio, self.path.stat().st_size)

    def _schema(self, s: McapSchema) -> None:
        self.schemas[s.id] = RosbagsSchema(s.id, s.name, s.encoding, s.data.decode())

    def _channel(self, ch: McapChannel) -> None:
        """A connection for a channel record (as rosbags' summary reader makes them)."""
        if ch.id in self.channels:
            return
        schema = self.schemas.get(ch.schema_id)
        name = schema.name if schema is not None else "__schemaless__"
        self.channels[ch.id] = RosbagsChannel(ch.id, name, ch.topic, ch.message_encoding, b"")
        ext = ConnectionExtRosbag2(
            ch.message_encoding, parse_qos(ch.metadata.get("offered_qos_profiles", ""))
        )
        self.connections.append(
            Connection(ch.id, ch.topic, name, get_msgdef(schema), "", 0, ext, self)
        )

    def _chunk(self, chunk: McapChunk, pos: int, end: int) -> None:
        """Check one chunk whole (decompression, CRC, every record) and index it as rosbags'
        summary reader would."""
        raw = decompress(
            chunk.data, chunk.compression, chunk.uncompressed_size, chunk.uncompressed_crc
        )
        records = breakup_chunk(replace(chunk, compression="", data=raw))
        t0, t1 = chunk.message_start_time, chunk.message_end_time
        counts: Counter[int] = Counter()
        spans: dict[int, tuple[int, int]] = {}
        for r in records:
            if isinstance(r, McapSchema):
                self._schema(r)
            elif isinstance(r, McapChannel):
                self._channel(r)
            elif isinstance(r, Message) and t0 <= r.log_time <= t1:  # those rosbags yields
                counts[r.channel_id] += 1
                lo, hi = spans.get(r.channel_id, (r.log_time, r.log_time))
                spans[r.channel_id] = (min(lo, r.log_time), max(hi, r.log_time))
        self._found.append((counts, spans))
        self.chunks.append(
            McapChunkInfo(
                t0,
                t1,
                pos,
                end - pos,
                {},
                0,
                chunk.compression,
                len(chunk.data),
                chunk.uncompressed_size,
                dict(counts),
            )
        )

    def _scan(self, bio: BinaryIO, size: int) -> None:
        rep = self.report
        bio.seek(0)
        records = iter(StreamReader(bio, emit_chunks=True, record_size_limit=size).records)
        damaged = _Damaged(rep)
        pos, chunk_no, header, data_end = 8, 0, False, False
        unchunked = 0
        while not data_end:
            try:
                rec = next(records)
            except StopIteration:
                break
            except DAMAGE as err:
                if not header:
                    msg = f"not an mcap file ({_short(err)})"
                    raise ReaderError2(msg) from err
                if bio.tell() >= size or isinstance(err, RecordLengthLimitExceeded):
                    # (a record longer than what is left of the file: it was cut short)
                    bio.seek(pos)
                    in_chunk = bio.read(1) == b"\x06"
                    rep.problems.append(_cut(chunk_no + in_chunk, in_chunk, False))
                else:
                    rep.problems.append(f"unreadable from byte {pos:,} ({_short(err)})")
                rep.complete = False
                rep.stopped = True
                break
            end = bio.tell()
            if isinstance(rec, MessageIndex):
                damaged.index(len(rec.records))
            else:
                damaged.other()
            if isinstance(rec, McapHeader):
                if rec.profile != "ros2":
                    msg = f"mcap profile {rec.profile!r} is not ros2"
                    raise ReaderError2(msg)
                header = True
                self.data_start = end
            elif isinstance(rec, McapSchema):
                self._schema(rec)
            elif isinstance(rec, McapChannel):
                self._channel(rec)
            elif isinstance(rec, McapChunk):
                chunk_no += 1
                try:
                    self._chunk(rec, pos, end)
                except DAMAGE as err:
                    rep.problems.append(f"chunk {chunk_no} unreadable ({_short(err)})")
                    damaged.chunk()
            elif isinstance(rec, Message):
                unchunked += 1
                rep.add(rec.log_time)
            elif isinstance(rec, DataEnd):
                data_end = True
            pos = end
        damaged.other()
        if data_end:  # the summary repeats the schemas and channels (of damaged chunks too)
            with suppress(*DAMAGE):
                for rec in records:
                    if isinstance(rec, McapSchema):
                        self._schema(rec)
                    elif isinstance(rec, McapChannel):
                        self._channel(rec)
        orphans = 0
        for found, spans in self._found:
            for cid, k in found.items():
                if cid not in self.channels:
                    orphans += k
                    continue
                rep.messages += k
                rep.start, rep.end = min(rep.start, spans[cid][0]), max(rep.end, spans[cid][1])
        if orphans:
            rep.problems.append(f"{orphans:,} messages on channels whose record was lost")
            rep.lost += orphans
        if data_end and not rep.problems and self.open_error:
            rep.problems.append(f"summary unreadable ({self.open_error}); every message read")
        self.data_end = pos
        if unchunked and self.chunks:  # rosbags reads messages outside chunks only without any
            rep.messages -= unchunked
            rep.lost += unchunked
            rep.problems.append(f"{unchunked:,} messages outside chunks not read")
        counts: Counter[int] = Counter()
        for c in self.chunks:
            counts.update(c.channel_count)
        if not self.chunks:
            counts.update({c.id: 0 for c in self.connections})
        self.connections = [c._replace(msgcount=counts.get(c.id, 0)) for c in self.connections]
        n = rep.messages
        self.statistics = Statistics(
            n, len(self.schemas), len(self.channels), 0, 0, len(self.chunks), rep.start, rep.end,
            dict(counts),
        )  # fmt: skip
        self.metadata = self.metadata._replace(
            duration=rep.end - rep.start + 1 if n else 0,
            start_time=rep.start if n else _MAX,
            end_time=rep.end + 1 if n else 0,
            message_count=n,
        )


# --- opening -----------------------------------------------------------------------------------


def _ros2_files(folder: Path) -> tuple[list[Path], dict[str, Any] | None, str | None]:
    """The storage files of a ROS 2 bag folder (those metadata.yaml lists when it can be read,
    else every .mcap and .db3 in it in name order), the metadata, and what is wrong with it."""
    import yaml

    meta: dict[str, Any] | None = None
    problem = None
    names: list[str] = []
    yml = folder / "metadata.yaml"
    if not yml.exists():
        problem = "no metadata.yaml"
    else:
        try:
            info = yaml.safe_load(yml.read_text())["rosbag2_bagfile_information"]
            names = [Path(p).name for p in info["relative_file_paths"]]
            meta = info
        except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
            problem = f"metadata.yaml unreadable ({_short(err)})"
            meta = None
    found = sorted(
        (p for p in folder.iterdir() if p.suffix in (".mcap", ".db3") and p.is_file()),
        key=lambda p: [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", p.name)],
    )
    listed = [folder / n for n in names if (folder / n).is_file()]
    return listed or found, meta, problem


def open_recovered(
    paths: Sequence[Path],
    typestore: Any,
    *,
    ros1: bool,
    scan: bool = False,
    cause: str = "",
    totals: tuple[int, int] | None = None,
) -> tuple[AnyReader, Recovery]:
    """An open ``AnyReader`` on what is readable of a recording, and what was recovered.

    Args:
        paths: the ROS 1 ``.bag`` files, or one ROS 2 bag folder.
        typestore: rosbags' type store for messages whose definition the recording lacks.
        ros1: ROS 1 files (else a ROS 2 folder).
        scan: rebuild every index by reading the files in sequence (a chunk turned out to be
            damaged while the recording's own index was read).
        cause: why the ordinary reader failed (the reason when nothing else is found).
        totals: (messages, duration [ns]) the recording's own index announced.

    Raises:
        NothingRecoveredError: the damage comes before the first readable message.
        BagError: the input is no recording of its kind.
    """
    parts: list[Any]
    reasons: list[str] = []
    if ros1:
        files = [Path(p) for p in paths]
        parts = [_Bag1(p, scan=scan) for p in files]
        storages = parts
    else:
        folder = Path(paths[0])
        if folder.is_file():  # storage files named directly
            files, meta, problem = [Path(p) for p in paths], None, None
        else:
            files, meta, problem = _ros2_files(folder)
        if not files:
            msg = f"no .mcap or .db3 storage file in {folder}"
            raise BagError(msg)
        if problem:
            reasons.append(problem)
        if meta is not None and totals is None:
            with suppress(KeyError, TypeError, ValueError):
                totals = (int(meta["message_count"]), int(meta["duration"]["nanoseconds"]))
        parts = []
        for f in files:
            r = Reader2(f)
            if f.suffix == ".mcap":
                r.storage = _Mcap(f, scan=scan)
            parts.append(r)
        storages = [r.storage for r in parts]
    reader = AnyReader(files, default_typestore=typestore)
    reader.readers = parts
    try:
        reader.open()
    except Exception as err:  # rosbags' several error types for unreadable input
        if not is_damage(err):
            raise
        raise BagError(_short(err)) from err
    reports = [getattr(s, "report", None) or _sqlite_report(s) for s in storages]
    for f, rep in zip(files, reports):
        reasons.extend(f"{f.name}: {p}" if len(files) > 1 else p for p in rep.problems)
    damaged = any(rep.problems for rep in reports)
    if not reasons:  # the ordinary reader failed on something the scan did not find
        reasons.append(cause or "index unreadable")
        damaged = True
    got = [rep for rep in reports if rep.messages]
    n = sum(rep.messages for rep in got)
    reason = "; ".join(reasons)
    if n == 0:
        with suppress(Exception):
            reader.close()
        msg = f"damaged ({reason}) and nothing before the damage is readable"
        raise NothingRecoveredError(msg)
    seconds = (max(rep.end for rep in got) - min(rep.start for rep in got)) / 1e9
    whole = [rep.total for rep in reports]
    if totals is None and all(w is not None for w in whole):
        spans = [w for w in whole if w is not None and w[0]]
        totals = (sum(w[0] for w in spans), max(w[2] for w in spans) - min(w[1] for w in spans))
    recovery = Recovery(
        reason,
        n,
        seconds,
        totals[0] if totals else None,
        totals[1] / 1e9 if totals else None,
        damaged,
        max(got, key=lambda rep: rep.end).stopped,  # the part that lasts longest stops early
    )
    return reader, recovery


def _sqlite_report(storage: Any) -> _Report:
    """What rosbags' sqlite3 reader says its file holds (read as it is)."""
    rep = _Report()
    md = storage.metadata
    if md.message_count:
        rep.intact(md.message_count, md.start_time, md.end_time - 1)
    return rep
