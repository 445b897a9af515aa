"""A run's ``RobotStateSeries`` (one message) -> the ``<ns>/joint_states``, ``<ns>/foot_pressure``
and ``/tf`` messages the per-sample streams would have carried, serialized, for the bag.

The sim publishes a run's stream samples as one message (rclpy's cost is per message); the bag
keeps the per-sample topics that ROS tools and DESIGN.md expect. Serializing ~300 messages per
run per topic one by one with ``rclpy.serialization.serialize_message`` costs 28 us per
JointState and 11 us per FootPressure (measured here), which on 2 cores shared with the sim
workers would give back most of what batching saved. The messages of one run differ only in
fixed-size numeric fields (stamp, positions, forces), so :class:`RowSerializer` lets rclpy
serialize one template message, locates those fields' bytes in it, and writes every row's
values into copies of the template with numpy. Neither rclpy nor rosbags serializes many
messages at once; the output deserializes to the same messages as ``serialize_message``'s
(tested; the bytes differ only in CDR alignment padding, which rclpy leaves uninitialised).
"""
from __future__ import annotations

import array
import copy
from typing import Mapping

import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from gait_interfaces.msg import FootPressure
from gait_sim_node.sim_params import on_grid

#: (dtype, count) of a field that varies per row: count 1 = a scalar, n = an array of exactly n.
FieldSpec = tuple[np.dtype, int]

_STAMP_FIELDS = {"header.stamp.sec": (np.dtype("<i4"), 1), "header.stamp.nanosec": (np.dtype("<u4"), 1)}
_FORCES = ("left_front", "left_back", "right_front", "right_back")


def _set_path(msg, path: str, value) -> None:
    *parents, leaf = path.split(".")
    for p in parents:
        msg = getattr(msg, p)
    setattr(msg, leaf, value)


def _value_of_bytes(dtype: np.dtype, count: int, byte: int):
    """A field value whose every byte is ``byte``: a Python scalar, or an ``array.array``."""
    values = np.frombuffer(bytes([byte]) * (dtype.itemsize * count), dtype=dtype)
    if count == 1:
        return values[0].item()
    return array.array(values.dtype.char, values.astype(values.dtype.newbyteorder("=")).tobytes())


class RowSerializer:
    """Serialize many messages of one type that differ from ``template`` only in ``fields``.

    Args:
        template: the message every row starts from (its strings and array lengths fix the layout).
        fields: attribute path (``"header.stamp.sec"``, ``"position"``) -> (little-endian dtype,
            count); an array field must have exactly ``count`` elements in every row.
    Raises:
        ValueError: a field's bytes cannot be located in the serialized template.
    """

    def __init__(self, template, fields: Mapping[str, FieldSpec]):
        self.fields = dict(fields)
        base = serialize_message(template)
        if base[1] != 1:     # CDR encapsulation: 0x0001 = little endian, as the dtypes here
            raise ValueError("the middleware serializes big-endian CDR; RowSerializer writes little-endian")
        self.template = np.frombuffer(base, dtype=np.uint8)
        self.offsets: dict[str, int] = {}
        for path, (dtype, count) in self.fields.items():
            # Serialize with the field's bytes all 0x00, all 0xFF, all 0x5A and all 0xA5: its bytes
            # are where the four probes hold exactly those. (Comparing only two probes is not
            # enough: rclpy leaves CDR alignment padding uninitialised, so padding differs too.)
            size = dtype.itemsize * count
            hits = np.ones(len(self.template), dtype=bool)
            for byte in (0x00, 0xFF, 0x5A, 0xA5):
                msg = copy.deepcopy(template)
                _set_path(msg, path, _value_of_bytes(dtype, count, byte))
                probe = np.frombuffer(serialize_message(msg), dtype=np.uint8)
                if len(probe) != len(self.template):
                    raise ValueError(f"{path}: the message size depends on its value (give {count} elements)")
                hits &= probe == byte
            found = np.flatnonzero(hits)
            if len(found) != size or found[-1] - found[0] + 1 != size:
                raise ValueError(f"{path}: its {size} bytes were not found in the serialized message")
            self.offsets[path] = int(found[0])

    def with_template(self, template) -> "RowSerializer":
        """The same fields over another template of the same layout (same type, same string and
        array lengths, e.g. another trial_id of the same length): one serialization, no search.
        Raises ValueError when the serialized size differs (the layout cannot be the same)."""
        base = np.frombuffer(serialize_message(template), dtype=np.uint8)
        if len(base) != len(self.template):
            raise ValueError("the template's layout differs (serialized size)")
        other = copy.copy(self)
        other.template = base
        return other

    def serialize(self, columns: Mapping[str, np.ndarray]) -> list[bytes]:
        """One serialized message per row: ``columns[path]`` is (N,) for a scalar field, (N, count)
        for an array field; every field of ``fields`` must be given."""
        missing = set(self.fields) - set(columns)
        if missing:
            raise ValueError(f"no values for {sorted(missing)}")
        n = len(next(iter(columns.values())))
        rows = np.tile(self.template, (n, 1))
        for path, values in columns.items():
            dtype, count = self.fields[path]
            off, size = self.offsets[path], dtype.itemsize * count
            v = np.ascontiguousarray(np.asarray(values).reshape(n, count), dtype=dtype)
            rows[:, off:off + size] = v.view(np.uint8).reshape(n, size)
        return [r.tobytes() for r in rows]


def _stamps_ns(series) -> np.ndarray:
    """(N,) int64 ns of the samples' stamps (run_start + stamps[k], rounded as the live stream)."""
    start_ns = int(series.run_start.sec) * 1_000_000_000 + int(series.run_start.nanosec)
    return start_ns + np.round(np.frombuffer(series.stamps, dtype=float) * 1e9).astype(np.int64)


def _on_grid(series, every: int) -> tuple[np.ndarray, np.ndarray]:
    """(sample positions, their stamps [int ns]) of a RobotStateSeries' samples on the grid of a
    stream decimated to ``every`` (``gait_sim_node.sim_params.on_grid``, the message's rule)."""
    sel = np.flatnonzero(on_grid(np.frombuffer(series.index, dtype=np.uint32), every))
    return sel, _stamps_ns(series)[sel]


def _stamp_columns(ns: np.ndarray) -> dict:
    return {"header.stamp.sec": ns // 1_000_000_000, "header.stamp.nanosec": ns % 1_000_000_000}


class StreamExpander:
    """Turns RobotStateSeries messages into the serialized stream messages of their samples.
    Keeps one JointState serializer per joint-name list and one FootPressure serializer per
    trial_id length (the layouts depend on the names and on the trial_id's length)."""

    def __init__(self) -> None:
        self._js: dict[tuple, RowSerializer] = {}
        self._fp: dict[int, tuple[str, RowSerializer]] = {}      # trial_id length -> (last trial_id, serializer)
        self._tf: dict[tuple, object] = {}

    def tf(self, series) -> list[bytes]:
        """The serialized ``tf2_msgs/TFMessage`` of every sample on the /tf grid (the sim's own
        template, ``gait_sim_node.sim_messages.TfTemplate``, filled for all of them at once)."""
        every = int(series.tf_every)
        frames = tuple(zip(series.tf_parent, series.tf_child))
        if not every or not frames:
            return []
        sel, stamps = _on_grid(series, every)
        values = np.frombuffer(series.tf_transforms, dtype=float).reshape(-1, len(frames), 7)
        if len(values) != len(sel):
            raise ValueError(f"robot_state_series: {len(values)} poses for {len(sel)} samples on the /tf grid")
        if not len(sel):
            return []
        template = self._tf.get(frames)
        if template is None:
            from gait_sim_node.sim_messages import TfTemplate      # loads MuJoCo: only once /tf is recorded
            template = self._tf[frames] = TfTemplate(frames)
        return template.fill_rows(values, stamps)

    def joint_states(self, series) -> list[bytes]:
        """The serialized ``sensor_msgs/JointState`` of every sample on the /joint_states grid."""
        every = int(series.joint_states_every)
        if not every:
            return []
        names = tuple(series.name)
        j = len(names)
        sel, stamps = _on_grid(series, every)
        ser = self._js.get(names)
        if ser is None:
            template = JointState(name=list(names))
            template.position, template.velocity, template.effort = (array.array("d", bytes(8 * j)) for _ in range(3))
            vec = (np.dtype("<f8"), j)
            ser = self._js[names] = RowSerializer(template, {**_STAMP_FIELDS, "position": vec,
                                                             "velocity": vec, "effort": vec})
        cols = _stamp_columns(stamps)
        for f in ("position", "velocity", "effort"):
            cols[f] = np.frombuffer(getattr(series, f), dtype=float).reshape(-1, j)[sel]
        return ser.serialize(cols) if len(sel) else []

    def foot_pressure(self, series) -> list[bytes]:
        """The serialized ``gait_interfaces/FootPressure`` of every sample on the /foot_pressure grid."""
        every = int(series.foot_pressure_every)
        if not every:
            return []
        sel, stamps = _on_grid(series, every)
        if not len(sel):
            return []
        # the layout depends on the trial_id's length only: the fields are located once per length
        length = len(series.trial_id.encode())
        trial_id, ser = self._fp.get(length, ("", None))
        if ser is None or trial_id != series.trial_id:
            template = FootPressure(trial_id=series.trial_id)
            ser = ser.with_template(template) if ser is not None else RowSerializer(template, {
                **_STAMP_FIELDS, "repetition": (np.dtype("<u4"), 1), "phase": (np.dtype("u1"), 1),
                **{f: (np.dtype("<f8"), 1) for f in _FORCES}})
            self._fp[length] = (series.trial_id, ser)
        cols = _stamp_columns(stamps)
        cols["repetition"] = np.full(len(sel), int(series.repetition))
        cols["phase"] = np.frombuffer(series.phase, dtype=np.uint8)[sel]
        for f in _FORCES:
            cols[f] = np.frombuffer(getattr(series, f), dtype=float)[sel]
        return ser.serialize(cols)
