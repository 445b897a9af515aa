"""Crash-safe rosbag2 recording and reading with rosbags (no rclpy in this module).

A bag is a folder ``bags/<run-name>/`` with ``metadata.yaml`` and one sqlite3 storage file,
as ``ros2 bag record`` writes it, readable by ``ros2 bag info`` (Jazzy) and by rosbags.

Why not the plain ``rosbags.rosbag2.Writer``: it keeps every message in one open sqlite
transaction and writes ``metadata.yaml`` only in ``close()``, so a killed process leaves an
empty, unreadable bag. :class:`BagRecorder` commits the transaction and rewrites
``metadata.yaml`` (atomically, by rename) every ``flush_interval_s``; after SIGKILL the bag
holds every message up to the last flush and opens normally. (This touches the writer's
storage connection, ``writer.storage.conn``: pinned rosbags 0.11.9, covered by tests.)
"""
from __future__ import annotations

import pathlib
import threading
import time
from dataclasses import dataclass
from io import StringIO
from typing import Iterator

from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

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

    ``write(topic, msgtype, cdr_bytes, stamp_ns)``; ``msgtype`` like ``sensor_msgs/msg/JointState``.
    """

    def __init__(self, path: str | pathlib.Path, flush_interval_s: float = 1.0, typestore=None):
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._typestore = typestore or make_typestore()
        self._writer = Writer(self.path, version=8)
        self._writer.open()
        self._connections: dict[tuple[str, str], object] = {}
        self._lock = threading.Lock()
        self._flush_interval_s = flush_interval_s
        self._last_flush = 0.0
        self._closed = False
        self.flush()

    @property
    def message_count(self) -> int:
        return sum(self._writer.counts.values())

    def _connection(self, topic: str, msgtype: str):
        key = (topic, msgtype)
        conn = self._connections.get(key)
        if conn is None:
            qos = self._latched_qos() if topic.endswith(LATCHED_TOPIC_SUFFIXES) else ()
            conn = self._writer.add_connection(topic, msgtype, typestore=self._typestore,
                                               offered_qos_profiles=qos)
            self._connections[key] = conn
        return conn

    @staticmethod
    def _latched_qos():
        from rosbags.rosbag2.metadata import Qos  # noqa: F401  (type only)
        from rosbags.interfaces import ConnectionExtRosbag2  # noqa: F401
        from rosbags.rosbag2.enums import (QosDurability, QosHistory, QosLiveliness,
                                           QosReliability)
        from rosbags.rosbag2.metadata import QosTime
        inf = QosTime(sec=2147483647, nsec=4294967295)
        return [Qos(history=QosHistory.KEEP_LAST, depth=1, reliability=QosReliability.RELIABLE,
                    durability=QosDurability.TRANSIENT_LOCAL, deadline=inf, lifespan=inf,
                    liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=inf,
                    avoid_ros_namespace_conventions=False)]

    def write(self, topic: str, msgtype: str, data: bytes, stamp_ns: int) -> None:
        with self._lock:
            if self._closed:
                return
            self._writer.write(self._connection(topic, msgtype), int(stamp_ns), data)
            if time.monotonic() - self._last_flush >= self._flush_interval_s:
                self._flush_locked()

    def flush(self) -> None:
        """Commit every message written so far and rewrite metadata.yaml to match."""
        with self._lock:
            if not self._closed:
                self._flush_locked()

    def _flush_locked(self) -> None:
        self._writer.storage.conn.commit()
        w = self._writer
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
        yaml = YAML(typ="safe")
        yaml.default_flow_style = False
        text = StringIO()
        yaml.dump({"rosbag2_bagfile_information": info}, text)
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(text.getvalue())
        tmp.replace(self.path / "metadata.yaml")
        self._last_flush = time.monotonic()

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._writer.close()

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
