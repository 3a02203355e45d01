"""BagWriter, recover_bag and read_bag without ROS (rosbags only)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_typestore

from hls_tools import bag as bag_module
from hls_tools.bag import BagError, BagWriter, message_definition, read_bag, recover_bag
from hls_controller.controller_state import FIELDS

from .synthetic import second_order_step, write_run_bag

JAZZY = get_typestore(Stores.ROS2_JAZZY)
LATCHED = Qos(
    QosHistory.KEEP_LAST,
    1,
    QosReliability.RELIABLE,
    QosDurability.TRANSIENT_LOCAL,
    QosTime(0, 0),
    QosTime(0, 0),
    QosLiveliness.AUTOMATIC,
    QosTime(0, 0),
    False,
)


def _float64(value: float) -> bytes:
    return bytes(JAZZY.serialize_cdr(JAZZY.types["std_msgs/msg/Float64"](data=value), "std_msgs/msg/Float64"))


def _values(bag: Path, topic: str):
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype).data) for c, t, raw in reader.messages(conns)]


def _kill(bag: Path, into: Path) -> Path:
    """What SIGKILL leaves: the files as they are on disk right now (no close)."""
    shutil.copytree(bag, into)
    return into


def test_writer_produces_mcap_v9_with_counts_and_custom_data(tmp_path):
    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        a = writer.add_topic("/a", "std_msgs/msg/Float64")
        b = writer.add_topic("/hls/design", "std_msgs/msg/String", offered_qos=[LATCHED])
        for k in range(10):
            writer.write(a, 1_000 + k, _float64(k))
        writer.write(
            b,
            5,
            bytes(JAZZY.serialize_cdr(JAZZY.types["std_msgs/msg/String"](data="{}"), "std_msgs/msg/String")),
        )
        writer.set_custom_data("hls.note", "hello")
        assert writer.message_counts() == {"/a": 10, "/hls/design": 1}
        with pytest.raises(BagError, match="/a"):
            writer.add_topic("/a", "std_msgs/msg/Float64")
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (info["storage_identifier"], info["version"]) == ("mcap", 9)
    assert info["custom_data"] == {"hls.note": "hello"}
    meta = bag_module.read_bag_metadata(bag)
    assert meta.message_counts == {"/a": 10, "/hls/design": 1}
    assert meta.message_types == {"/a": "std_msgs/msg/Float64", "/hls/design": "std_msgs/msg/String"}
    assert [v for _t, v in _values(bag, "/a")] == [float(k) for k in range(10)]
    with AnyReader([bag]) as reader:
        design = next(c for c in reader.connections if c.topic == "/hls/design")
        assert design.ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL


def test_writer_refuses_an_existing_path_and_bad_chunk_size(tmp_path):
    (tmp_path / "old").mkdir()
    with pytest.raises(BagError, match="bag_path.*exists already"):
        BagWriter(tmp_path / "old")
    for bad in (0, 10, 2**21, 1.5, True):
        with pytest.raises(BagError, match="chunk_size_bytes"):
            BagWriter(tmp_path / "new", chunk_size_bytes=bad)
    assert not (tmp_path / "new").exists()


def test_flush_writes_completed_chunks_that_survive_a_kill(tmp_path):
    bag = tmp_path / "bag"
    writer = BagWriter(bag, chunk_size_bytes=2**20).open()
    topic = writer.add_topic("/a", "std_msgs/msg/Float64")
    for k in range(100):
        writer.write(topic, k, _float64(k))
    assert writer.flush() is True
    assert writer.flush() is False  # nothing pending
    for k in range(100, 150):
        writer.write(topic, k, _float64(k))  # pending: lost by a kill
    killed = _kill(bag, tmp_path / "killed")
    writer.close()

    assert not (killed / "metadata.yaml").exists()
    with pytest.raises(BagError, match="recover_bag"):
        read_bag(killed)
    report = recover_bag(killed)
    assert (report.chunks, report.messages, report.message_counts) == (1, 100, {"/a": 100})
    assert report.discarded_bytes == 0  # the pending chunk never reached the file
    assert _values(killed, "/a") == [(k, float(k)) for k in range(100)]
    # The intact bag has everything.
    assert len(_values(bag, "/a")) == 150


def test_chunk_size_closes_chunks_while_writing(tmp_path):
    bag = tmp_path / "bag"
    writer = BagWriter(bag, chunk_size_bytes=1024).open()
    topic = writer.add_topic("/a", "std_msgs/msg/Float64")
    for k in range(500):
        writer.write(topic, k, _float64(k))
    assert writer.chunks_written >= 500 * 12 // 1024  # each record is > 12 bytes
    killed = _kill(bag, tmp_path / "killed")
    writer.close()
    report = recover_bag(killed)
    assert report.chunks == writer.chunks_written
    assert 0 < report.messages < 500
    assert _values(killed, "/a") == [(k, float(k)) for k in range(report.messages)]


def _small_chunk_bag(tmp_path: Path):
    """A closed bag with small chunks; returns its mcap bytes and, per flush, the file size
    and the number of messages written so far."""
    bag = tmp_path / "src"
    writer = BagWriter(bag, chunk_size_bytes=2**20).open()
    topic = writer.add_topic("/a", "std_msgs/msg/Float64", offered_qos=[LATCHED])
    header_end = (bag / "src.mcap").stat().st_size
    assert header_end > 8  # the MCAP header is on disk from the start
    boundaries = [(0, 0), (header_end, 0)]
    for k in range(120):
        writer.write(topic, 10 * k, _float64(k))
        if k % 10 == 9:
            writer.flush()
            boundaries.append(((bag / "src.mcap").stat().st_size, k + 1))
    writer.close()
    return (bag / "src.mcap").read_bytes(), boundaries


@settings(max_examples=25, deadline=None)
@given(fraction=st.floats(min_value=0.0, max_value=1.0))
def test_recovery_of_a_truncated_file_keeps_exactly_a_prefix(tmp_path_factory, fraction):
    tmp_path = tmp_path_factory.mktemp("trunc")
    data, boundaries = _small_chunk_bag(tmp_path)
    data_end = boundaries[-1][0]
    cut = int(fraction * data_end)  # from an empty file to the end of the data section
    bag = tmp_path / "cut"
    bag.mkdir()
    (bag / "cut.mcap").write_bytes(data[:cut])
    report = recover_bag(bag, keep_original=False)
    below = max(n for size, n in boundaries if size <= cut)
    above = min(n for size, n in boundaries if size >= cut)
    # Complete chunks survive; a chunk whose index records were cut off survives too.
    assert report.messages in (below, above)
    assert _values(bag, "/a") == [(10 * k, float(k)) for k in range(report.messages)]
    assert not (bag / "cut.mcap.killed").exists()
    if report.messages:
        with AnyReader([bag]) as reader:
            conn = reader.connections[0]
            assert conn.ext.offered_qos_profiles == [LATCHED]  # QoS carried over


def test_recover_bag_errors_and_complete_bags(tmp_path):
    with pytest.raises(BagError, match="not a directory"):
        recover_bag(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="exactly one .mcap"):
        recover_bag(empty)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="MCAP magic"):
        recover_bag(junk)
    bag = tmp_path / "ok"
    with BagWriter(bag) as writer:
        writer.write(writer.add_topic("/a", "std_msgs/msg/Float64"), 1, _float64(1.0))
    before = (bag / "ok.mcap").read_bytes()
    assert recover_bag(bag).was_complete
    assert (bag / "ok.mcap").read_bytes() == before


def test_message_definition_sources():
    known = message_definition("sensor_msgs/msg/JointState")
    assert known.source == "typestore"
    assert known.rihs01 == JAZZY.hash_rihs01("sensor_msgs/msg/JointState")
    # nav_msgs/Goals is newer than rosbags' Jazzy store; its .msg is in the venv's share/.
    goals = message_definition("nav_msgs/Goals", typestore=get_typestore(Stores.ROS2_JAZZY))
    assert goals.source == "share" and goals.msgtype == "nav_msgs/msg/Goals"
    generated = json.loads((Path(sys.prefix) / "share/nav_msgs/msg/Goals.json").read_text())
    assert goals.rihs01 == generated["type_hashes"][0]["hash_string"]  # rosidl's own hash
    unknown = message_definition("no_such_msgs/msg/Thing")
    assert unknown.source == "unknown" and unknown.msgdef == ""
    with pytest.raises(BagError, match="pkg/msg/Name"):
        message_definition("nonsense")


def test_unknown_type_is_still_recorded_and_the_bag_stays_readable(tmp_path):
    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        thing = writer.add_topic("/thing", "no_such_msgs/msg/Thing")
        writer.write(thing, 1, b"\x00\x01\x00\x00\xde\xad\xbe\xef")
        writer.write(writer.add_topic("/a", "std_msgs/msg/Float64"), 2, _float64(2.0))
    with AnyReader([bag]) as reader:
        assert reader.topics["/thing"].msgcount == 1
        raw = [r for c, _t, r in reader.messages([c for c in reader.connections if c.topic == "/thing"])]
        assert raw == [b"\x00\x01\x00\x00\xde\xad\xbe\xef"]
    assert [v for _t, v in _values(bag, "/a")] == [2.0]


def test_read_bag_returns_the_synthetic_run(tmp_path):
    run = second_order_step(0.5, 300.0, 1e-3, 0.01, 1e-4, 0.05, initial_m=2e-3)
    bag = write_run_bag(tmp_path / "case2_step" / "bag", run, preset="case2", design_revision=4)
    data = read_bag(bag)
    n = run.time_s.size
    assert data.metadata.storage_id == "mcap" and data.metadata.version == 9
    assert data.message_counts["/ballscrew/true_state"] == n
    assert data.message_counts["/hls/design"] == 1 and data.design_count == 1
    np.testing.assert_allclose(data.true_state.stamp_s, run.time_s, atol=1e-9)
    np.testing.assert_array_equal(data.true_state.position_m, run.position_m)
    np.testing.assert_array_equal(data.true_state.velocity_m_s, run.velocity_m_s)
    np.testing.assert_allclose(data.joint_states.position_m, run.position_m, atol=0.5e-7 + 1e-15)
    np.testing.assert_allclose(data.true_state.receipt_s, run.time_s, atol=1e-9)
    np.testing.assert_array_equal(data.reference.data, run.reference_m)
    np.testing.assert_array_equal(data.current_command.data, run.current_a)
    assert set(data.controller_state.fields) == set(FIELDS)
    np.testing.assert_array_equal(data.controller_state["reference_m"], run.reference_m)
    np.testing.assert_array_equal(data.controller_state["design_revision"], np.full(n, 4.0))
    with pytest.raises(BagError, match="no field 'nonsense'"):
        data.controller_state["nonsense"]
    np.testing.assert_allclose(data.clock.data, run.time_s, atol=1e-9)
    assert data.design["weight"]["preset"] == "case2"
    # A bag of the earlier format (/hls/design, one axis) reads as axis /ballscrew.
    assert data.namespace == "/ballscrew" and data.designs[0][1]["weight"]["preset"] == "case2"


def test_read_bag_rejects_a_controller_state_row_that_does_not_match_its_label(tmp_path):
    bag = tmp_path / "bad"
    T = JAZZY.types
    with BagWriter(bag) as writer:
        conn = writer.add_topic("/ballscrew/controller_state", "std_msgs/msg/Float64MultiArray")
        layout = T["std_msgs/msg/MultiArrayLayout"](
            dim=[T["std_msgs/msg/MultiArrayDimension"](label="stamp_s|reference_m", size=2, stride=2)],
            data_offset=0,
        )
        msg = T["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.array([1.0, 2.0, 3.0]))
        writer.write(conn, 1, bytes(JAZZY.serialize_cdr(msg, "std_msgs/msg/Float64MultiArray")))
    with pytest.raises(BagError, match="3 values for 2 fields"):
        read_bag(bag)


@pytest.mark.slow
def test_analysis_modules_do_not_import_rclpy(tmp_path):
    run = second_order_step(0.5, 300.0, 1e-3, 0.01, 1e-4, 0.05)
    bag = write_run_bag(tmp_path / "bag", run)
    code = (
        "import sys\n"
        "from hls_tools import bag, metrics, report\n"
        f"assert report.main([{str(bag)!r}, '--out', {str(tmp_path / 'out')!r}]) == 0\n"
        "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
        "assert not bad, bad\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "report.md").exists()


class _SmallDisk:
    """The writer module's ``os`` on a file system of ``capacity`` bytes: its files' sizes
    (what is in ``root``) count, a write beyond the capacity writes what fits and then fails
    with ENOSPC, as on a small tmpfs."""

    def __init__(self, root: Path, capacity: int) -> None:
        import os

        self._os, self.root, self.capacity = os, root, capacity

    def __getattr__(self, name):
        return getattr(self._os, name)

    def _used(self) -> int:
        return sum(p.stat().st_size for p in self.root.rglob("*") if p.is_file())

    def _room(self) -> int:
        return max(self.capacity - self._used(), 0)

    def write(self, fd, data):
        import errno

        room = self._room()
        if room == 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return self._os.write(fd, bytes(memoryview(data).cast("B")[:room]))

    def posix_fallocate(self, fd, offset, length):
        import errno

        if length > self._room():
            raise OSError(errno.ENOSPC, "No space left on device")
        self._os.posix_fallocate(fd, offset, length)

    def statvfs(self, path):
        class Stat:
            f_bavail, f_frsize = self._room(), 1

        return Stat()


def test_a_full_disk_ends_the_bag_cleanly_with_every_message_written(tmp_path, monkeypatch):
    from hls_tools.bag import BagDiskFull, reserve_bytes
    from hls_tools.bag import writer as writer_module

    chunk = 16 * 1024
    disk = _SmallDisk(tmp_path, capacity=reserve_bytes(chunk) + 200 * 1024)
    monkeypatch.setattr(writer_module, "os", disk)
    bag = tmp_path / "bag"
    writer = BagWriter(bag, chunk_size_bytes=chunk).open()
    topic = writer.add_topic("/a", "std_msgs/msg/Float64")
    written = 0
    with pytest.raises(BagDiskFull, match="disk full") as raised:
        for k in range(10**6):
            writer.write(topic, k, _float64(k))
            written += 1
    assert raised.value.free_bytes < chunk and written > 2000
    with pytest.raises(BagDiskFull):
        writer.write(topic, 0, _float64(0.0))  # nothing more after the fault
    writer.set_custom_data("hls.note", "disk full")
    writer.close()  # the reserve makes room for the close
    assert not (bag / writer_module.RESERVE_NAME).exists()
    values = _values(bag, "/a")
    # Every message written before the failing one, the failing one included (it was in the
    # pending chunk when its close failed), and nothing else.
    assert [v for _t, v in values] == [float(k) for k in range(len(values))]
    assert written <= len(values) <= written + 1
    assert bag_module.read_bag_metadata(bag).message_counts["/a"] == len(values)


def test_no_room_for_the_reserve_is_refused_before_anything_is_recorded(tmp_path, monkeypatch):
    from hls_tools.bag import writer as writer_module

    monkeypatch.setattr(writer_module, "os", _SmallDisk(tmp_path, capacity=100 * 1024))
    with pytest.raises(BagError, match="reserves for its close"):
        BagWriter(tmp_path / "bag").open()
    assert not (tmp_path / "bag").exists()
