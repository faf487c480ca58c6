import numpy as np
import pytest

from bags.errors import BagError
from bags.reader import typestore_for
from bags.writer import COSTMAP_TOPIC, PEOPLE_TOPIC, OutputBag


def _write(path, **kw):
    values = np.zeros(120 * 120, np.int8)
    values[:3] = [0, 50, 100]
    with OutputBag(path, **kw) as out:
        for k in range(3):
            out.write_costmap(k * 100_000_000, "odom", np.array([-12.0 + k, -12.0]), 0.2, values)
            out.write_people(k * 100_000_000, "odom", np.array([[1.0, 2.0], [3.0, 4.0]]))
    return out


def test_output_bag_round_trip_with_rosbags(tmp_path):
    from rosbags.highlevel import AnyReader

    out = _write(tmp_path / "bag")
    assert out.counts == {COSTMAP_TOPIC: 3, PEOPLE_TOPIC: 3}
    assert not list(tmp_path.glob(".*partial"))
    with AnyReader([tmp_path / "bag"], default_typestore=typestore_for(False)) as r:
        msgs = [(c.topic, r.deserialize(raw, c.msgtype)) for c, _, raw in r.messages()]
    grids = [m for t, m in msgs if t == COSTMAP_TOPIC]
    assert len(grids) == 3 and grids[1].info.origin.position.x == pytest.approx(-11.0)
    assert grids[0].info.width == 120 and grids[0].data[:3].tolist() == [0, 50, 100]
    people = [m for t, m in msgs if t == PEOPLE_TOPIC]
    assert [(p.position.x, p.position.y) for p in people[0].poses] == [(1.0, 2.0), (3.0, 4.0)]
    q = [
        (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)
        for p in people[0].poses
    ]
    assert q == [(0.0, 0.0, 0.0, 1.0)] * 2  # unrotated


def test_output_bag_read_by_independent_mcap_reader(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    _write(tmp_path / "bag")
    (mcap_file,) = (tmp_path / "bag").glob("*.mcap")
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        seen = [(ch.topic, msg) for _, ch, _, msg in reader.iter_decoded_messages()]
    grid = next(m for t, m in seen if t == COSTMAP_TOPIC)
    assert grid.header.frame_id == "odom" and grid.info.resolution == pytest.approx(0.2)
    assert list(grid.data[:3]) == [0, 50, 100]
    assert sum(t == PEOPLE_TOPIC for t, _ in seen) == 3


def test_refuses_to_overwrite_and_to_write_into_inputs(tmp_path):
    _write(tmp_path / "bag")
    with pytest.raises(BagError, match="exists; pass --force"):
        OutputBag(tmp_path / "bag")
    _write(tmp_path / "bag", force=True)
    src = tmp_path / "input_bag"
    src.mkdir()
    with pytest.raises(BagError, match="into the input recording"):
        OutputBag(src / "out", inputs=(src,))


def _crash_while_writing(path):
    with OutputBag(path) as out:
        out.write_people(0, "odom", np.zeros((1, 2)))
        raise RuntimeError


def test_failure_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError):
        _crash_while_writing(tmp_path / "bag")
    assert not (tmp_path / "bag").exists() and not list(tmp_path.iterdir())


def test_the_topics_are_the_configured_ones(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "bag"
    with OutputBag(path, costmap_topic="/robot/social", people_topic="/robot/people") as out:
        out.write_costmap(1, "odom", np.zeros(2), 0.2, np.zeros(4, np.int8))
        out.write_people(1, "odom", np.zeros((1, 2)))
    (mcap_file,) = path.glob("*.mcap")
    with open(mcap_file, "rb") as f:
        topics = [c.topic for _, c, _ in make_reader(f).iter_messages()]
    assert topics == ["/robot/social", "/robot/people"]
