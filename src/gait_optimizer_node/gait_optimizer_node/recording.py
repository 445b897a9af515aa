"""Crash-safe rosbag2 recording and reading with rosbags (no rclpy in this module).

A bag is a folder ``bags/<run-name>/`` with ``metadata.yaml`` and one sqlite3 storage file,
as ``ros2 bag record`` writes it, readable by ``ros2 bag info`` (Jazzy) and by rosbags.

Why not the plain ``rosbags.rosbag2.Writer``: it keeps every message in one open sqlite
transaction and writes ``metadata.yaml`` only in ``close()``, so a killed process leaves an
empty, unreadable bag. :class:`BagRecorder` commits the transaction and rewrites
``metadata.yaml`` (atomically, by rename) every ``flush_interval_s``; after SIGKILL the bag
opens normally and lists every message up to the last flush (the storage may hold the few
committed in the instant before the kill too). (This touches the writer's
storage connection, ``writer.storage.conn``: pinned rosbags 0.11.9, covered by tests.)
"""
from __future__ import annotations

import pathlib
import threading
import time
from dataclasses import dataclass
from typing import Iterator

from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
import yaml

#: QoS written into the bag's metadata: latched topics must be replayed transient-local.
LATCHED_TOPIC_SUFFIXES = ("robot_gait", "human_reference")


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
    """The ROS 2 Jazzy typestore of rosbags plus this project's gait_interfaces messages."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for d in interface_dirs()[:1]:
        types = {}
        for msg in sorted(d.glob("*.msg")):
            types.update(get_types_from_msg(msg.read_text(), f"gait_interfaces/msg/{msg.stem}"))
        store.register(types)
    return store


class BagRecorder:
    """Thread-safe, crash-safe rosbag2 (sqlite3) writer for serialized CDR messages.

    ``write(topic, msgtype, cdr_bytes, stamp_ns)`` from any thread; ``msgtype`` like
    ``sensor_msgs/msg/JointState``. One writer thread owns the sqlite connection (sqlite
    objects may only be used by the thread that made them) and does the disk I/O, so
    executor threads only enqueue.
    """

    _STOP = object()

    def __init__(self, path: str | pathlib.Path, flush_interval_s: float = 1.0, typestore=None):
        import queue
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            raise FileExistsError(f"bag {self.path} exists already")
        self._typestore = typestore or make_typestore()
        self._flush_interval_s = flush_interval_s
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
    def message_count(self) -> int:
        """Messages written to the storage so far."""
        return self._count

    def write(self, topic: str, msgtype: str, data: bytes, stamp_ns: int) -> None:
        if self._closed:
            return
        if self._error is not None:
            raise RuntimeError(f"bag writer {self.path} failed: {self._error}")
        self._queue.put((topic, msgtype, bytes(data), int(stamp_ns)))

    def flush(self) -> None:
        """Commit every message written so far and rewrite metadata.yaml to match (blocks)."""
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

    # ---- the writer thread ---------------------------------------------------------------
    def _loop(self, opened: threading.Event) -> None:
        import queue
        try:
            writer = Writer(self.path, version=8)
            writer.open()
        except BaseException as exc:  # reported to the constructor
            self._error = exc
            opened.set()
            return
        connections: dict[tuple[str, str], object] = {}
        last_flush = time.monotonic()
        self._flush_metadata(writer)
        opened.set()
        while True:
            try:
                item = self._queue.get(timeout=self._flush_interval_s)
            except queue.Empty:
                item = None
            try:
                if item is self._STOP:
                    writer.close()
                    return
                if isinstance(item, threading.Event):
                    self._flush_metadata(writer)
                    last_flush = time.monotonic()
                    item.set()
                    continue
                if item is not None:
                    topic, msgtype, data, stamp = item
                    key = (topic, msgtype)
                    conn = connections.get(key)
                    if conn is None:
                        qos = self._latched_qos() if topic.endswith(LATCHED_TOPIC_SUFFIXES) else ()
                        conn = connections[key] = writer.add_connection(
                            topic, msgtype, typestore=self._typestore, offered_qos_profiles=qos)
                    writer.write(conn, stamp, data)
                    self._count += 1
                if time.monotonic() - last_flush >= self._flush_interval_s:
                    self._flush_metadata(writer)
                    last_flush = time.monotonic()
            except BaseException as exc:  # keep the bag consistent up to the last flush
                self._error = exc
                if isinstance(item, threading.Event):
                    item.set()
                if item is self._STOP:
                    return

    @staticmethod
    def _latched_qos():
        from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                        QosReliability, QosTime)
        inf = QosTime(2147483647, 4294967295)
        return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                    inf, inf, QosLiveliness.AUTOMATIC, inf, avoid_ros_namespace_conventions=False)]

    def _flush_metadata(self, w) -> None:
        """Commit the open transaction; write metadata.yaml describing exactly what is committed."""
        w.storage.conn.commit()
        count = sum(w.counts.values())
        start = w.min_timestamp if count else 0
        duration = max(0, w.max_timestamp - w.min_timestamp) if count else 0
        from rosbags.rosbag2.metadata import dump_qos_v8
        name = f"{self.path.name}.db3"
        info = {
            "version": 8,
            "storage_identifier": "sqlite3",
            "relative_file_paths": [name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": c.topic, "type": c.msgtype,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": dump_qos_v8(c.ext.offered_qos_profiles),
                                    "type_description_hash": c.digest},
                 "message_count": w.counts[c.id]}
                for c in w.connections],
            "compression_format": "",
            "compression_mode": "",
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": None,
            "ros_distro": "jazzy",
        }
        # PyYAML's C dumper: a short window between the commit and the metadata rename.
        text = yaml.dump({"rosbag2_bagfile_information": info}, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                         default_flow_style=False)
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(text)
        tmp.replace(self.path / "metadata.yaml")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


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

    def format(self) -> str:
        """Text in the layout of ``ros2 bag info``."""
        lines = [
            f"Files:             {', '.join(p.name for p in sorted(self.path.glob('*.db3')) or sorted(self.path.glob('*.mcap')))}",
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


def summarize(path: str | pathlib.Path) -> BagSummary:
    """Summary of a bag (what ``ros2 bag info`` prints)."""
    path = pathlib.Path(path)
    with Reader(path) as reader:
        topics = [TopicSummary(c.topic, c.msgtype, c.msgcount) for c in reader.connections]
        return BagSummary(path=path, storage="mcap" if any(path.glob("*.mcap")) else "sqlite3",
                          duration_s=reader.duration / 1e9 if reader.message_count else 0.0,
                          start_ns=reader.start_time if reader.message_count else 0,
                          end_ns=reader.end_time if reader.message_count else 0,
                          message_count=reader.message_count, topics=sorted(topics, key=lambda t: t.name),
                          size_bytes=sum(f.stat().st_size for f in path.iterdir() if f.is_file()))


def iter_messages(path: str | pathlib.Path, topics: list[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield ``(topic, msgtype, stamp_ns, cdr_bytes)`` in time order."""
    with Reader(pathlib.Path(path)) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, stamp, data in reader.messages(connections=conns):
            yield conn.topic, conn.msgtype, stamp, bytes(data)


def deserialize(path: str | pathlib.Path, topic: str) -> list:
    """All messages of ``topic`` decoded with rosbags' typestore (dataclass-like objects)."""
    store = make_typestore()
    return [store.deserialize_cdr(data, msgtype) for _, msgtype, _, data in iter_messages(path, [topic])]
