"""Recordings cut short or damaged (bags/recover.py), and stamps that never pair (§3).

The damaged copies are made from intact ones written here; what must come back is computed
from the intact recording's own index (rosbags' readers), and the frames are compared with
those of the intact replay.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import struct
import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest

from bags.errors import BagError
from bags.reader import Recording, SyncConfig
from bags.recover import RecoveredWarning
from sampleworld.world import Sprite, write_sample
from tests.bags.conftest import MS, write_recording
from tests.realdata import REAL

SCAN_WAIT = 150 * MS  # a frame waits for its scan up to the scan tolerance (100 ms)


def _sprite(h=300, w=120):
    yy, xx = np.mgrid[0:h, 0:w]
    mask = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2 < 1
    return Sprite(np.full((h, w, 3), 60, np.uint8), mask)


def _digest(*arrays):
    h = hashlib.sha1()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _key(f):
    """Everything a frame carries: stamp, images, camera, scan and goal."""
    sc, g = f.scan, f.goal
    return (
        f.rgbd.stamp_ns,
        _digest(f.rgbd.rgb, f.rgbd.depth, f.rgbd.camera.K),
        f.rgbd.camera.frame_id,
        None if sc is None else (sc.stamp_ns, _digest(sc.ranges)),
        None if g is None else (g.frame_id, tuple(g.xy)),
    )


def _replay(path):
    """Frame keys (as the replay opens a recording: frames placed by TF) and the recording."""
    with Recording([path], tf_target="odom", robot_frame="base_footprint") as rec:
        return [_key(f) for f in rec.frames()], rec


def _replay_warned(path):
    with pytest.warns(RecoveredWarning) as caught:
        frames, rec = _replay(path)
    texts = [str(w.message) for w in caught if w.category is RecoveredWarning]
    assert len(texts) == 1, texts
    return frames, rec, texts[0]


@dataclass(frozen=True)
class Chunk:
    """One chunk as the intact recording's index has it: bytes [start, end), messages."""

    start: int
    end: int
    topics: Counter
    first: int  # stamps [ns] of its first and last message
    last: int

    @property
    def count(self):
        return sum(self.topics.values())


def _storage(path):
    return path if path.is_file() else next(path.glob("*.mcap"))


def _chunks(path):
    """The chunks of an intact recording, from rosbags' index readers."""
    if path.is_file():
        from rosbags.rosbag1 import Reader

        with Reader(path) as r:
            topic = {c.id: c.topic for c in r.connections}
            return [
                Chunk(
                    ci.pos,
                    r.chunks[ci.pos].datapos + r.chunks[ci.pos].datasize,
                    Counter({topic[k]: v for k, v in ci.connection_counts.items()}),
                    ci.start_time,
                    ci.end_time - 1,
                )
                for ci in r.chunk_infos
            ]
    from rosbags.rosbag2.storage_mcap import McapReader

    r = McapReader(_storage(path))
    r.open()
    try:
        topic = {c.id: c.topic for c in r.connections}
        return [
            Chunk(
                c.chunk_start_offset,
                c.chunk_start_offset + c.chunk_length,
                Counter({topic[k]: v for k, v in c.channel_count.items()}),
                c.message_start_time,
                c.message_end_time,
            )
            for c in r.chunks
        ]
    finally:
        r.close()


def _copy(src, dst):
    if src.is_file():
        shutil.copy(src, dst)
    else:
        shutil.copytree(src, dst)
    return dst, _storage(dst)


def _metadata(path):
    import yaml

    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return meta["message_count"], meta["duration"]["nanoseconds"]


def _sample(tmp_path_factory, ros1):
    """The sample recording (0.6 s: 6 frames in 7 to 8 chunks), its intact replay and chunks."""
    name = "ros1" if ros1 else "ros2"
    out = tmp_path_factory.mktemp(name) / ("sample.bag" if ros1 else "sample")
    write_sample(out, [_sprite()], ros1=ros1, duration=0.6, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecoveredWarning)
        frames, rec = _replay(out)
    assert rec.recovery is None and len(frames) == 6
    return out, frames, _chunks(out)


@pytest.fixture(scope="module")
def ros2_sample(tmp_path_factory):
    return _sample(tmp_path_factory, ros1=False)


@pytest.fixture(scope="module")
def ros1_sample(tmp_path_factory):
    return _sample(tmp_path_factory, ros1=True)


@pytest.fixture(params=["ros2", "ros1"])
def sample(request):
    return request.getfixturevalue(f"{request.param}_sample")


@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.9])
def test_a_sample_cut_short_replays_up_to_the_cut(sample, tmp_path, fraction):
    src, intact, chunks = sample
    dst, f = _copy(src, tmp_path / src.name)
    cut = int(f.stat().st_size * fraction)
    f.write_bytes(f.read_bytes()[:cut])
    whole = [c for c in chunks if c.end <= cut]
    i = len(whole)  # the first chunk lost
    where = f"in chunk {i + 1}" if chunks[i].start < cut else f"after chunk {i}"
    n = sum(c.count for c in whole)
    seconds = (max(c.last for c in whole) - min(c.first for c in whole)) / 1e9

    frames, rec, text = _replay_warned(dst)

    if src.is_file():  # a ROS 1 bag cut short has lost its index: no totals
        of_m = of_s = ""
    else:  # metadata.yaml says what the whole recording held
        total, duration = _metadata(src)
        of_m, of_s = f" of {total:,}", f" of {duration / 1e9:.1f} s"
    assert text == (
        f"{dst.name}: damaged (cut short {where}): recovered {n:,}{of_m} messages, "
        f"{seconds:.1f} s{of_s}"
    )
    r = rec.recovery
    assert (r.messages, r.seconds, r.damaged, r.cut_short) == (n, seconds, True, True)
    # the frames before the damage are those of the intact replay; none is made up at the cut
    assert frames == intact[: len(frames)]
    t_lost = chunks[i].first
    assert len(frames) >= sum(k[0] < t_lost - SCAN_WAIT for k in intact)
    assert len(frames) < len(intact)


def test_a_ros2_recording_without_metadata_reads_whole(ros2_sample, tmp_path):
    src, intact, _ = ros2_sample
    total, duration = _metadata(src)
    dst, _ = _copy(src, tmp_path / "nometa")
    (dst / "metadata.yaml").unlink()
    frames, rec, text = _replay_warned(dst)
    assert text == f"nometa: no metadata.yaml: read {total:,} messages, {duration / 1e9:.1f} s"
    assert frames == intact
    r = rec.recovery
    assert (r.messages, r.damaged, r.cut_short, r.total_messages) == (total, False, False, total)


def test_a_ros2_recording_killed_while_recording(ros2_sample, tmp_path):
    # no metadata.yaml and the mcap cut short: what rosbag2 leaves when it is killed
    src, intact, chunks = ros2_sample
    dst, f = _copy(src, tmp_path / "killed")
    (dst / "metadata.yaml").unlink()
    cut = (chunks[5].start + chunks[5].end) // 2
    f.write_bytes(f.read_bytes()[:cut])
    n = sum(c.count for c in chunks[:5])
    frames, rec, text = _replay_warned(dst)
    assert text.startswith(
        f"killed: damaged (no metadata.yaml; cut short in chunk 6): recovered {n:,} messages, "
    )
    assert rec.recovery.total_messages is None and frames == intact[: len(frames)]


def test_a_ros1_bag_never_indexed_reads_whole(ros1_sample, tmp_path):
    # what rosbag record leaves when it stops between chunks: index_pos 0, no index
    src, intact, chunks = ros1_sample
    data = bytearray(src.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    (index_pos,) = struct.unpack_from("<Q", data, at)
    data[at : at + 8] = bytes(8)
    dst = tmp_path / "unindexed.bag"
    dst.write_bytes(bytes(data[:index_pos]))
    n = sum(c.count for c in chunks)
    seconds = (chunks[-1].last - chunks[0].first) / 1e9
    frames, rec, text = _replay_warned(dst)
    assert text == (
        f"unindexed.bag: damaged (not indexed): recovered all {n:,} messages, {seconds:.1f} s"
    )
    assert frames == intact and not rec.recovery.cut_short


def _damage_a_chunk(src, dst):
    """Damage the chunk holding the 4th colour image (index intact); that chunk."""
    dst, f = _copy(src, dst)
    chunks = _chunks(src)
    rgb = next(t for t in chunks[0].topics | chunks[1].topics if t.endswith("rgb/image_raw"))
    c = [c for c in chunks if c.topics[rgb]][3]
    data = bytearray(f.read_bytes())
    if src.is_file():  # the colour image's record header says it is longer than the chunk
        from rosbags.rosbag1 import Reader

        with Reader(src) as r:
            conn = next(x.id for x in r.connections if x.topic == rgb)
            off = next(ix.offset for ix in r.indexes[conn] if ix.chunk_pos == c.start)
            at = r.chunks[c.start].datapos + off
        data[at : at + 4] = struct.pack("<L", 0xFFFF_FFF0)
    else:  # a wrong checksum of the uncompressed chunk (op, length, 3 × uint64, crc)
        data[c.start + 33 : c.start + 37] = struct.pack("<I", 0x1234_5678)
    f.write_bytes(bytes(data))
    return dst, chunks.index(c) + 1, c


def test_a_damaged_chunk_is_left_out_and_the_rest_replayed(sample, tmp_path):
    # the index is intact: the damage shows only when the stream reaches the chunk
    src, intact, chunks = sample
    dst, k, c = _damage_a_chunk(src, tmp_path / src.name)
    total = sum(x.count for x in chunks)
    frames, rec, text = _replay_warned(dst)
    why = "chunk checksum mismatch" if not src.is_file() else "header could not be read from file"
    assert text.startswith(
        f"{dst.name}: damaged (chunk {k} unreadable ({why})): recovered "
        f"{total - c.count:,} of {total:,} messages, "
    )
    assert rec.recovery.messages == total - c.count and not rec.recovery.cut_short
    # frames away from the lost chunk are the intact ones; those that needed it are missing
    by_stamp = {k[0]: k for k in intact}
    near = [k[0] for k in frames if c.first - SCAN_WAIT <= k[0] <= c.last + SCAN_WAIT]
    assert [k for k in frames if k[0] not in near] == [
        k for k in intact if not c.first - SCAN_WAIT <= k[0] <= c.last + SCAN_WAIT
    ]
    assert all(k[0] in by_stamp for k in frames)
    missing = set(by_stamp) - {k[0] for k in frames}
    assert len(missing) == c.topics[next(t for t in c.topics if t.endswith("rgb/image_raw"))]
    assert all(c.first - SCAN_WAIT <= s <= c.last + SCAN_WAIT for s in missing)


def test_a_bz2_bag_with_a_damaged_chunk_cut_short(tmp_path):
    # compressed chunks: one does not decompress, the bag ends inside another (no index)
    src = write_recording(tmp_path / "z.bag", "ros1", n=10, compression="bz2", chunk_bytes=800)
    with Recording([src]) as rec:
        intact = [(int(f.rgbd.rgb[0, 0, 0]), float(f.rgbd.depth[0, 0])) for f in rec.frames()]
    assert intact == [(k, 1.0 + k) for k in range(10)]
    chunks = _chunks(src)
    assert len(chunks) >= 8
    data = bytearray(src.read_bytes())
    k = len(chunks) // 2  # (the first chunks hold the connection records)
    bad = chunks[k]
    mid = (bad.start + bad.end) // 2
    data[mid : mid + 8] = bytes(8)
    cut = (chunks[-2].start + chunks[-2].end) // 2
    (tmp_path / "d.bag").write_bytes(bytes(data[:cut]))
    n = sum(c.count for c in chunks[:-2]) - bad.count
    with pytest.warns(RecoveredWarning) as caught, Recording([tmp_path / "d.bag"]) as rec:
        got = [(int(f.rgbd.rgb[0, 0, 0]), float(f.rgbd.depth[0, 0])) for f in rec.frames()]
    assert [str(w.message) for w in caught] == [
        f"d.bag: damaged (chunk {k + 1} unreadable (invalid data stream); cut short in chunk "
        f"{len(chunks) - 1}): recovered {n:,} messages, "
        f"{(chunks[-3].last - chunks[0].first) / 1e9:.1f} s"
    ]
    assert rec.recovery.messages == n
    # every frame that came out is the one recorded (red = k, depth = 1 + k)
    assert got == [(k, 1.0 + k) for k, _ in got] and 0 < len(got) < 10
    assert set(got) < set(intact)


@pytest.mark.parametrize("storage", ["ros1", "mcap"])
def test_damage_before_anything_readable_is_one_clear_error(tmp_path, storage):
    path = write_recording(tmp_path / ("r.bag" if storage == "ros1" else "r"), storage)
    f = _storage(path)
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(
        BagError,
        match=r"cannot read .*: damaged \(cut short in chunk 1\) and nothing before the damage "
        r"is readable$",
    ):
        Recording([path]).__enter__()


class _NoPeople:
    def detect(self, rgb):
        from perception.detector import Detections

        return Detections.empty()


class _FlatCost:
    def predict_grids(self, grids):
        return np.zeros((len(grids), *grids.shape[2:]), np.float32)


def test_a_replay_of_a_recording_cut_short_is_complete_and_marked(ros2_sample, tmp_path):
    from socialnav.replay.recording import replay_recording

    src, _, chunks = ros2_sample  # (the summary is built alike for both formats)
    dst, f = _copy(src, tmp_path / src.name)
    k = len(chunks) // 2
    f.write_bytes(f.read_bytes()[: chunks[k].start + 100])
    with pytest.warns(RecoveredWarning):
        summary = replay_recording(
            [dst], tmp_path / "out", _NoPeople(), _FlatCost(), progress=False, quiet=True
        )
    n = sum(c.count for c in chunks[:k])
    assert summary["recovered"]["messages"] == n
    assert summary["recovered"]["reason"] == f"cut short in chunk {k + 1}"
    assert summary["recovered"]["damaged"] and summary["recovered"]["cut_short"]
    assert summary == json.loads((tmp_path / "out" / "summary.json").read_text())
    lines = (tmp_path / "out" / "tracks.jsonl").read_text().splitlines()
    assert len(lines) == summary["frames"]["processed"] > 0


# --- §3: colour and depth stamps that never pair -----------------------------------------------


def test_depth_always_60_ms_late_says_by_how_much(tmp_path):
    path = write_recording(tmp_path / "late", "mcap", depth_offset_ns=60 * MS)
    with Recording([path]) as rec:
        assert list(rec.frames()) == []
    # frame 0's depth is 60 ms after it; the others' nearest is the previous frame's, 40 ms
    assert rec.pairing_note == (
        "no colour image paired with a depth image: the smallest colour-depth stamp gap was "
        "40.0 ms, over the pairing tolerance of 16.7 ms; raise it with --pair-tolerance-ms MS "
        "(60 pairs every colour image)"
    )
    assert rec.skipped["no depth image within the pairing tolerance"] == 5
    with Recording([path], sync=SyncConfig(pair_tolerance_ns=60 * MS)) as rec:
        assert len(list(rec.frames())) == 5 and rec.pairing_note is None


def test_half_a_frame_period_would_pair_the_neighbours_depth(tmp_path):
    # why the tolerance is not derived from the frame rate: at 10 Hz half a period is 50 ms,
    # and depth 60 ms late is 40 ms before the next colour image, so every image but the first
    # pairs with the depth image of the frame before it (depth = 1 + k belongs to frame k)
    path = write_recording(tmp_path / "late", "mcap", depth_offset_ns=60 * MS)
    with Recording([path], sync=SyncConfig(pair_tolerance_ns=50 * MS)) as rec:
        got = [(int(f.rgbd.rgb[0, 0, 0]), float(f.rgbd.depth[0, 0])) for f in rec.frames()]
    assert got == [(1, 1.0), (2, 2.0), (3, 3.0), (4, 4.0)]
    assert rec.pairing_note is None


def test_a_replay_that_pairs_nothing_warns_once_with_the_numbers(tmp_path, capsys):
    from socialnav.replay.recording import replay_recording

    path = write_recording(tmp_path / "late", "mcap", depth_offset_ns=60 * MS)
    summary = replay_recording([path], tmp_path / "out", _NoPeople(), _FlatCost(), progress=False)
    assert summary["frames"]["read"] == 0 and "recovered" not in summary
    assert capsys.readouterr().err.splitlines() == [
        "warning: late: no colour image paired with a depth image: the smallest colour-depth "
        "stamp gap was 40.0 ms, over the pairing tolerance of 16.7 ms; raise it with "
        "--pair-tolerance-ms MS (60 pairs every colour image)"
    ]


def test_frames_that_pair_give_no_note(tmp_path):
    with Recording([write_recording(tmp_path / "ok", "mcap")]) as rec:
        assert len(list(rec.frames())) == 5
    assert rec.pairing_note is None


def test_calibration_says_why_there_is_no_frame(tmp_path):
    from calib.errors import CalibError
    from socialnav.calibrate import calibrate

    path = write_recording(tmp_path / "late", "mcap", depth_offset_ns=60 * MS)
    with pytest.raises(
        CalibError,
        match=r"^cannot estimate the floor: no colour image paired with a depth image: the "
        r"smallest colour-depth stamp gap was 40\.0 ms, over the pairing tolerance of 16\.7 ms; "
        r"raise it with --pair-tolerance-ms MS \(60 pairs every colour image\)$",
    ):
        calibrate([path])


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real not present")
def test_real_hsr_bags_say_how_far_colour_and_depth_are_apart(capsys):
    import re

    from socialnav.cli import main

    pattern = re.compile(
        r"no colour image paired with a depth image: the smallest colour-depth stamp gap was "
        r"(\d+\.\d) ms, over the pairing tolerance of 16\.7 ms; raise it with "
        r"--pair-tolerance-ms MS \((\d+(?:\.\d)?) pairs every colour image\)"
    )
    for bag in sorted(REAL.glob("hero_rgbd_person_*.bag")):
        with Recording([bag]) as rec:
            assert list(rec.frames()) == []
        m = pattern.fullmatch(rec.pairing_note)
        assert m, rec.pairing_note
        gap, need = float(m[1]), float(m[2])
        assert 100 <= gap <= 340 and need >= gap  # one colour and one depth image each
        with Recording([bag], sync=SyncConfig(pair_tolerance_ns=round(need * MS))) as rec:
            assert len(list(rec.frames())) == 1
    assert main(["calib", str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and pattern.search(err[0]), err


def test_zstd_chunks_cut_short(tmp_path):
    # rosbag2's storage compression: zstd chunks, decompressed by rosbags while recovering
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    from bags.messages import MessageFactory
    from bags.reader import typestore_for
    from calib.records import Scan

    store = typestore_for(ros1=False)
    f = MessageFactory(store, ros1=False)
    path = tmp_path / "z"
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    rng = np.random.default_rng(0)
    with writer:
        conn = None
        for k in range(20):  # 200 kB each: six scans a chunk (over 1 MiB)
            ranges = rng.uniform(0.1, 25.0, 50_000).astype(np.float32)
            msg = f.scan(Scan(k * 100 * MS, "laser", -1.0, 1e-4, ranges, 0.05, 25.0))
            conn = conn or writer.add_connection("/scan", msg.__msgtype__, typestore=store)
            writer.write(conn, k * 100 * MS, f.serialize(msg))
    chunks = _chunks(path)
    assert [c.count for c in chunks] == [6, 6, 6, 2]
    mcap = _storage(path)
    assert b"zstd" in mcap.read_bytes()[:200]
    mcap.write_bytes(mcap.read_bytes()[: (chunks[2].start + chunks[2].end) // 2])
    with pytest.warns(RecoveredWarning) as caught, Recording([path], require_camera=False) as rec:
        stamps = [s.stamp_ns // MS for s in rec.scans()]
    assert [str(w.message) for w in caught] == [
        "z: damaged (cut short in chunk 3): recovered 12 of 20 messages, 1.1 s of 1.9 s"
    ]
    assert stamps == list(range(0, 1200, 100))


def test_a_bug_in_our_code_is_raised_not_taken_for_damage(tmp_path, monkeypatch):
    from bags.recover import is_damage

    bag = write_recording(tmp_path / "rec", "mcap", n=3)

    def buggy(self, wanted):  # our own code failing mid-stream, as a bug would
        yield from ()
        {}["missing"]

    monkeypatch.setattr(Recording, "_stream", buggy)
    with Recording([bag]) as rec, pytest.raises(KeyError, match="missing"):
        list(rec.frames())
    assert rec.recovery is None  # not "recovered"
    # a damage type raised by a library (here json's decoder) is damage; in our code, a bug
    with pytest.raises(json.JSONDecodeError) as by_library:
        json.loads('{"frames": ')
    assert is_damage(by_library.value)
    with pytest.raises(KeyError) as by_us:
        {}["missing"]
    assert not is_damage(by_us.value)
