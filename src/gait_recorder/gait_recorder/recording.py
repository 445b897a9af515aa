"""rosbag2 recording and reading with rosbags' public API (no rclpy in this module).

A bag is a folder ``bags/<run-name>/`` with ``metadata.yaml`` and one storage file, as
``ros2 bag record`` writes it: **MCAP** (``<run-name>.mcap``, Jazzy's default storage) unless
``sqlite3`` (``<run-name>.db3``) is asked for. Both are written by ``rosbags.rosbag2.Writer``
exactly as documented (``open`` / ``add_connection`` / ``write`` / ``close``), so a closed bag
opens with ``ros2 bag info`` (Jazzy), with rosbags, and (MCAP) with the ``mcap`` library.

What a killed recording leaves (rosbags 0.11.9, measured in test_recording.py and in the
README): rosbags' Writer writes ``metadata.yaml`` and the MCAP summary/footer only in
``close()``. Ctrl-C / SIGTERM close the bag cleanly (the graph's nodes close their recording
on the way down), so nothing is lost. After SIGKILL:

- MCAP: the file is append-only; rosbags' writer appends a chunk each time its buffered
  messages pass 1 MiB (a fixed size, rosbags has no option for it). Every complete chunk
  survives; the open chunk (at most ~1 MiB of the newest messages) is lost.
  :func:`recover` salvages the complete chunks with the ``mcap`` library's stream reader
  (public API, tolerant of the cut-off tail) and rewrites them as a complete bag with rosbags'
  Writer, the way ``ros2 bag reindex`` repairs a killed bag on a full install. The readers
  below (:func:`summarize`, :func:`iter_messages`, hence ``bag_info`` and ``replay``) do that
  by themselves for a bag folder without ``metadata.yaml``, unless its writer is still alive
  (a shared ``flock`` on the storage file marks a live recording: :class:`BagBusyError`).
- sqlite3: rosbags' sqlite3 writer holds all messages in one transaction that it commits in
  ``close()``; a killed sqlite3 recording keeps no message (it recovers to an empty bag).
  Use MCAP (the default) where a run may be killed.

The previous version of this module kept sqlite3 crash-safe by committing rosbags' private
``writer.storage.conn`` every second and re-writing rosbags' metadata code; MCAP's append-only
chunks give the same guarantee through the public API only (see issue 10).
"""
from __future__ import annotations

import fcntl
import os
import pathlib
import shutil
import threading
from dataclasses import dataclass
from typing import Iterator

from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

#: Storage formats a bag can be written in; the first is the default (Jazzy's default too).
BAG_FORMATS = ("mcap", "sqlite3")
DEFAULT_BAG_FORMAT = BAG_FORMATS[0]
_PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_SUFFIXES = {"mcap": ".mcap", "sqlite3": ".db3"}
#: rosbag2 metadata version (Jazzy writes version 8).
BAG_VERSION = 8

#: QoS written into the bag's metadata: latched topics must be replayed transient-local
#: (``<ns>/robot_description``: the URDF a viewer needs before the first pose).
LATCHED_TOPIC_SUFFIXES = ("robot_gait", "human_reference", "robot_description")


def interface_dirs() -> list[pathlib.Path]:
    """Directories holding gait_interfaces' ``msg/*.msg`` (installed share/ or the source tree)."""
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(pathlib.Path(get_package_share_directory("gait_interfaces")) / "msg")
    except Exception:  # not sourced: fall back to the source tree
        pass
    dirs.append(pathlib.Path(__file__).resolve().parents[2] / "gait_interfaces" / "msg")
    return [d for d in dirs if d.is_dir()]


def make_typestore():
    """The ROS 2 Jazzy typestore of rosbags plus this project's gait_interfaces messages.

    Standard types the graph publishes (sensor_msgs, std_msgs/String for robot_description,
    tf2_msgs/TFMessage for /tf, ...) are in rosbags' Jazzy store already, with the definitions
    the bag's schema then carries; only gait_interfaces is registered from its .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for d in interface_dirs()[:1]:
        types = {}
        for msg in sorted(d.glob("*.msg")):
            types.update(get_types_from_msg(msg.read_text(), f"gait_interfaces/msg/{msg.stem}"))
        store.register(types)
    return store


def check_bag_format(storage: str) -> str:
    """``storage`` if it is one of :data:`BAG_FORMATS`, else ValueError naming the choices."""
    if storage not in BAG_FORMATS:
        raise ValueError(f"bag format must be one of {', '.join(BAG_FORMATS)}, got {storage!r}")
    return storage


def latched_qos():
    """The offered QoS of a latched topic (transient-local, depth 1), as rosbags records it."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    inf = QosTime(2147483647, 4294967295)
    return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                inf, inf, QosLiveliness.AUTOMATIC, inf, avoid_ros_namespace_conventions=False)]


def _offered_qos(topic: str):
    return latched_qos() if topic.endswith(LATCHED_TOPIC_SUFFIXES) else ()


class BagRecorder:
    """Thread-safe rosbag2 writer (MCAP or sqlite3) for serialized CDR messages.

    ``write(topic, msgtype, cdr_bytes, stamp_ns)`` from any thread; ``msgtype`` like
    ``sensor_msgs/msg/JointState``. One writer thread owns the rosbags ``Writer`` (which is
    not thread-safe; its sqlite3 connection may only be used by the thread that made it) and
    does the disk I/O, so executor threads only enqueue. ``close()`` finalises the bag
    (``Writer.close``: MCAP summary + footer, ``metadata.yaml``).
    """

    _STOP = object()

    def __init__(self, path: str | pathlib.Path, storage: str = DEFAULT_BAG_FORMAT, typestore=None):
        import queue
        self.path = pathlib.Path(path)
        self.storage = check_bag_format(storage)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            raise FileExistsError(f"bag {self.path} exists already")
        self._typestore = typestore or make_typestore()
        # SimpleQueue: put() is one C call without Python-level locks, so an interrupt in the
        # middle of write() can never leave the queue locked for close().
        self._queue: "queue.SimpleQueue" = queue.SimpleQueue()
        self._closed = False
        self._error: BaseException | None = None
        self._count = 0
        opened = threading.Event()
        self._thread = threading.Thread(target=self._loop, args=(opened,), name=f"bag:{self.path.name}",
                                        daemon=True)
        self._thread.start()
        opened.wait()
        if self._error is not None:
            raise self._error

    @property
    def storage_file(self) -> pathlib.Path:
        """The bag's storage file (``<name>.mcap`` or ``<name>.db3``)."""
        return self.path / f"{self.path.name}{_SUFFIXES[self.storage]}"

    @property
    def message_count(self) -> int:
        """Messages handed to rosbags' Writer so far."""
        return self._count

    def write(self, topic: str, msgtype: str, data: bytes, stamp_ns: int) -> None:
        if self._closed:
            return
        if self._error is not None:
            raise RuntimeError(f"bag writer {self.path} failed: {self._error}")
        self._queue.put((topic, msgtype, bytes(data), int(stamp_ns)))

    def drain(self) -> None:
        """Block until every message written so far has been handed to rosbags' Writer.

        That is not a flush to disk: rosbags has no public flush. An MCAP chunk reaches the file
        when it is full, everything else in ``close()`` (see the module's docstring)."""
        if self._closed:
            return
        done = threading.Event()
        self._queue.put(done)
        done.wait()

    def close(self) -> None:
        """Write the remaining messages, finalise the bag (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(self._STOP)
        self._thread.join()
        if self._error is not None:
            raise RuntimeError(f"bag writer {self.path} failed: {self._error}")

    # ---- the writer thread ---------------------------------------------------------------
    def _loop(self, opened: threading.Event) -> None:
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=_PLUGINS[self.storage])
        try:
            writer.open()
        except BaseException as exc:  # reported to the constructor
            self._error = exc
            opened.set()
            return
        # A shared lock on the storage file while the writer lives (the kernel drops it when the
        # process dies): recover() refuses a bag that is still being recorded.
        live = open(self.storage_file, "rb")
        fcntl.flock(live, fcntl.LOCK_SH)
        opened.set()
        connections: dict[tuple[str, str], object] = {}
        while True:
            item = self._queue.get()
            if item is self._STOP:
                try:
                    writer.close()
                except BaseException as exc:
                    self._error = exc
                live.close()
                return
            if isinstance(item, threading.Event):
                item.set()
                continue
            if self._error is not None:  # drop further messages; close() still finalises
                continue
            topic, msgtype, data, stamp = item
            try:
                conn = connections.get((topic, msgtype))
                if conn is None:
                    conn = connections[(topic, msgtype)] = writer.add_connection(
                        topic, msgtype, typestore=self._typestore, offered_qos_profiles=_offered_qos(topic))
                writer.write(conn, stamp, data)
                self._count += 1
            except BaseException as exc:  # reported by the next write() / close()
                self._error = exc

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---- a bag cut short (SIGKILL) ----------------------------------------------------------
class BagBusyError(RuntimeError):
    """The bag is still being recorded (its writer is alive): it has no metadata.yaml yet."""


@dataclass
class Recovery:
    """What :func:`recover` kept of a bag whose writer was killed."""
    path: pathlib.Path
    storage: str
    messages: int           # messages kept (every message of every complete MCAP chunk)
    dropped_bytes: int      # bytes after the last complete chunk (an index, a cut-off chunk)

    def format(self) -> str:
        return (f"recovered {self.path}: its recording was cut short (no metadata.yaml); kept "
                f"{self.messages} messages, dropped {self.dropped_bytes} unreadable trailing bytes "
                f"({self.storage}; messages still in the writer's memory at the kill were never on disk)")


def storage_files(path: str | pathlib.Path) -> list[pathlib.Path]:
    """The bag's storage files (``*.mcap``, ``*.db3``)."""
    path = pathlib.Path(path)
    return sorted(p for p in path.iterdir() if p.is_file() and p.suffix in (".mcap", ".db3"))


def needs_recovery(path: str | pathlib.Path) -> bool:
    """True for a bag folder that has a storage file but no ``metadata.yaml`` (writer killed)."""
    path = pathlib.Path(path)
    return path.is_dir() and not (path / "metadata.yaml").exists() and bool(storage_files(path))


def _mcap_chunk_records(chunk) -> list | None:
    """The records of a complete MCAP chunk; None when the chunk was cut off."""
    import io

    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import StreamReader
    if chunk.compression == "":
        raw = chunk.data
    else:
        try:
            if chunk.compression == "zstd":
                import zstandard
                raw = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
            elif chunk.compression == "lz4":
                import lz4.frame
                raw = lz4.frame.decompress(chunk.data)
            else:
                return None
        except Exception:
            return None
    if len(raw) != chunk.uncompressed_size:
        return None
    if chunk.uncompressed_crc:
        import zlib
        if zlib.crc32(raw) != chunk.uncompressed_crc:
            return None
    records = []
    try:
        for rec in StreamReader(io.BytesIO(raw), skip_magic=True).records:
            records.append(rec)
    except EndOfFile:   # the end of the chunk's data
        pass
    return records


def _salvage_mcap(storage_file: pathlib.Path):
    """Schemas, channels and messages of every complete chunk of a (possibly cut-off) MCAP
    file, read with the ``mcap`` library; and the byte offset where the complete part ends."""
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader
    schemas, channels, messages = {}, {}, []
    good_end = 0
    with open(storage_file, "rb") as f:
        try:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    inner = _mcap_chunk_records(rec)
                    if inner is None:
                        break
                else:
                    inner = [rec]
                for r in inner:
                    if isinstance(r, Schema):
                        schemas[r.id] = r
                    elif isinstance(r, Channel):
                        channels[r.id] = r
                    elif isinstance(r, Message):
                        messages.append(r)
                if isinstance(rec, Footer):    # a complete file
                    good_end = storage_file.stat().st_size
                    break
                if isinstance(rec, Chunk):
                    good_end = f.tell()
        except Exception:   # the cut-off tail: a partial record header or body
            pass
    return schemas, channels, messages, good_end


def recover(path: str | pathlib.Path) -> Recovery | None:
    """Make a bag whose writer was killed (no ``metadata.yaml``) open again; None if it needs
    nothing. Every message that reached the storage file intact is kept (MCAP: every complete
    chunk; sqlite3: every committed row), rewritten as a complete bag by rosbags' Writer (its
    custom_data says it was recovered). Safe to interrupt and to repeat."""
    path = pathlib.Path(path)
    if not needs_recovery(path):
        return None
    (storage_file, *_) = storage_files(path)
    storage = "mcap" if storage_file.suffix == ".mcap" else "sqlite3"
    with open(storage_file, "rb") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BagBusyError(f"bag {path} is still being recorded: it opens once its recording is "
                               "closed") from None
        return _recover(path, storage_file, storage)


def _recover(path: pathlib.Path, storage_file: pathlib.Path, storage: str) -> Recovery:
    store = make_typestore()
    work = path.parent / f".{path.name}.recovering"
    shutil.rmtree(work, ignore_errors=True)
    new_bag = work / path.name          # the storage file is named after the bag folder
    kept = 0
    writer = Writer(new_bag, version=BAG_VERSION, storage_plugin=_PLUGINS[storage])
    with writer:
        if storage == "mcap":
            schemas, channels, messages, good_end = _salvage_mcap(storage_file)
            dropped = storage_file.stat().st_size - good_end
            conns = {}
            for msg in messages:
                conn = conns.get(msg.channel_id)
                if conn is None:
                    channel = channels.get(msg.channel_id)
                    schema = schemas.get(channel.schema_id) if channel is not None else None
                    if schema is None:
                        continue
                    conn = conns[msg.channel_id] = _add_connection(writer, store, channel.topic, schema.name,
                                                                   schema.data.decode())
                writer.write(conn, msg.log_time, msg.data)
                kept += 1
        else:   # sqlite3: what was committed (rosbags commits only in close(), so usually nothing)
            dropped = 0
            conns = {}
            try:
                with Reader(storage_file) as reader:
                    for c, stamp, data in reader.messages():
                        key = (c.topic, c.msgtype)
                        if key not in conns:
                            conns[key] = _add_connection(writer, store, c.topic, c.msgtype, c.msgdef.data)
                        writer.write(conns[key], stamp, data)
                        kept += 1
            except Exception:   # no committed schema at all
                pass
        writer.set_custom_data("recovered", f"writer killed; kept {kept} messages, dropped {dropped} bytes")
    new_file = new_bag / storage_file.name
    os.replace(new_file, storage_file)          # complete storage first, then the metadata
    os.replace(new_bag / "metadata.yaml", path / "metadata.yaml")
    shutil.rmtree(work, ignore_errors=True)
    return Recovery(path, storage, kept, dropped)


def _add_connection(writer, store, topic: str, msgtype: str, msgdef_text: str):
    if msgtype not in store.fielddefs and msgdef_text:   # a type this workspace does not define
        store.register(get_types_from_msg(msgdef_text, msgtype))
    return writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=_offered_qos(topic))


# ---- reading ----------------------------------------------------------------------------
@dataclass
class TopicSummary:
    name: str
    msgtype: str
    count: int


@dataclass
class BagSummary:
    path: pathlib.Path
    storage: str
    duration_s: float
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicSummary]
    size_bytes: int
    recovered: Recovery | None = None

    def format(self) -> str:
        """Text in the layout of ``ros2 bag info``."""
        lines = [
            f"Files:             {', '.join(p.name for p in storage_files(self.path))}",
            f"Bag size:          {self.size_bytes / 1024:.1f} KiB",
            f"Storage id:        {self.storage}",
            f"Duration:          {self.duration_s:.3f}s",
            f"Start:             {self.start_ns / 1e9:.3f} (ns {self.start_ns})",
            f"End:               {self.end_ns / 1e9:.3f} (ns {self.end_ns})",
            f"Messages:          {self.message_count}",
        ]
        rows = [f"Topic: {t.name} | Type: {t.msgtype} | Count: {t.count} | Serialization Format: cdr"
                for t in self.topics] or ["none"]
        lines.append("Topic information: " + rows[0])
        lines.extend(" " * 19 + row for row in rows[1:])
        return "\n".join(lines)


def open_bag(path: str | pathlib.Path, recover_killed: bool = True) -> tuple[pathlib.Path, Recovery | None]:
    """``path`` ready for rosbags' Reader: a killed recording is recovered first (unless
    ``recover_killed`` is False, then rosbags' error is raised)."""
    path = pathlib.Path(path)
    return path, (recover(path) if recover_killed else None)


def summarize(path: str | pathlib.Path, recover_killed: bool = True) -> BagSummary:
    """Summary of a bag (what ``ros2 bag info`` prints); MCAP or sqlite3."""
    path, recovered = open_bag(path, recover_killed)
    with Reader(path) as reader:
        topics = [TopicSummary(c.topic, c.msgtype, c.msgcount) for c in reader.connections]
        files = storage_files(path)
        return BagSummary(path=path, storage="mcap" if any(f.suffix == ".mcap" for f in files) else "sqlite3",
                          duration_s=reader.duration / 1e9 if reader.message_count else 0.0,
                          start_ns=reader.start_time if reader.message_count else 0,
                          end_ns=reader.end_time if reader.message_count else 0,
                          message_count=reader.message_count, topics=sorted(topics, key=lambda t: t.name),
                          size_bytes=sum(f.stat().st_size for f in path.iterdir() if f.is_file()),
                          recovered=recovered)


def iter_messages(path: str | pathlib.Path, topics: list[str] | None = None,
                  recover_killed: bool = True) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield ``(topic, msgtype, stamp_ns, cdr_bytes)`` in time order (MCAP or sqlite3)."""
    path, _ = open_bag(path, recover_killed)
    with Reader(path) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, stamp, data in reader.messages(connections=conns):
            yield conn.topic, conn.msgtype, stamp, bytes(data)


def deserialize(path: str | pathlib.Path, topic: str) -> list:
    """All messages of ``topic`` decoded with rosbags' typestore (dataclass-like objects)."""
    store = make_typestore()
    return [store.deserialize_cdr(data, msgtype) for _, msgtype, _, data in iter_messages(path, [topic])]
