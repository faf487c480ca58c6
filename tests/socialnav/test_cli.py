import json

import numpy as np
import pytest
import torch

from costmap.model import save_weights
from costmap.nets import SocialUNet
from socialnav.cli import main


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("w") / "w.safetensors"
    save_weights(SocialUNet(), "sunet", path, {"command": "test"})
    return path


def _scenes(tmp_path, lines):
    f = tmp_path / "scenes.jsonl"
    f.write_text("\n".join(lines) + "\n")
    return f


def test_costmap_writes_one_map_per_scene(tmp_path, weights, capsys):
    f = _scenes(
        tmp_path,
        [
            json.dumps({"people": [[1, 2], [50, 0]], "goal": [3, 3]}),
            json.dumps({"people": [], "goal": None}),
        ],
    )
    out = tmp_path / "c.npz"
    assert main(["costmap", "--scenes", str(f), "--out", str(out), "--model", str(weights)]) == 0
    cost = np.load(out)["cost"]
    assert cost.shape == (2, 120, 120) and cost.dtype == np.float32
    assert cost.min() >= 0.0 and cost.max() <= 1.0
    err = capsys.readouterr().err
    assert "1 people outside the 24 m grid were left out" in err
    assert "1 scenes have no goal" in err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"people": [[1, NaN]], "goal": [0, 1]}', "scenes.jsonl:1: person 0 must be finite"),
        ('{"people": [[1, 2]], "goal": [0, 1]}\n{oops', "scenes.jsonl:2: invalid JSON"),
        ('{"people": [[1, 2, 3]]}', "scenes.jsonl:1: person 0 must be a pair of numbers"),
    ],
)
def test_costmap_bad_input_exits_2_with_one_line(tmp_path, weights, capsys, content, message):
    f = _scenes(tmp_path, [content])
    out = tmp_path / "c.npz"
    assert main(["costmap", "--scenes", str(f), "--out", str(out), "--model", str(weights)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists() and not list(tmp_path.glob("*.npz"))


def test_costmap_missing_files(tmp_path, weights, capsys):
    assert main(["costmap", "--scenes", str(tmp_path / "nope.jsonl"), "--out", "x.npz"]) == 2
    assert "scene file not found" in capsys.readouterr().err
    f = _scenes(tmp_path, ['{"people": []}'])
    args = ["costmap", "--scenes", str(f), "--out", str(tmp_path / "c.npz")]
    assert main([*args, "--model", str(tmp_path / "none.safetensors")]) == 2
    assert "weights not found" in capsys.readouterr().err
    assert main(["costmap", "--scenes", str(f), "--out", str(tmp_path / "c.txt")]) == 2
    assert "must name a .npz file" in capsys.readouterr().err


def test_train_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "w.safetensors"
    out.write_bytes(b"x")
    assert main(["train", "--out", str(out), "--samples", "64", "--epochs", "1"]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert out.read_bytes() == b"x"


def test_eval_prints_table(weights, capsys):
    assert (
        main(["eval", "--set", "queue", "--n", "6", "--model", str(weights), "--workers", "1"]) == 0
    )
    out = capsys.readouterr().out
    assert "queue" in out and "95.75" in out and "no social map %" in out


def test_positive_counts(capsys):
    assert main(["eval", "--n", "0"]) == 2
    assert "--n must be positive" in capsys.readouterr().err
    for bad in ("-1", "nan", "inf"):
        assert main(["eval", "--cost-weight", bad]) == 2
        err = capsys.readouterr().err
        assert f"--cost-weight must be finite and ≥ 0, got {float(bad)}" in err


def test_device_reaches_the_detector_options(tmp_path, monkeypatch, capsys):
    import socialnav.demo as demo
    import socialnav.live.node as live

    seen = []
    monkeypatch.setattr(demo, "run_demo", lambda out, **kw: seen.append(kw))
    monkeypatch.setattr(live, "run_live", lambda cfg, **kw: seen.append(cfg.device) or _LIVE)
    assert main(["demo", "--out", str(tmp_path), "--device", "cuda:1"]) == 0
    assert main(["demo", "--out", str(tmp_path)]) == 0
    f = tmp_path / "p.yaml"
    f.write_text("device: auto\n")
    assert main(["live", "--ros2", "--params", str(f)]) == 0
    assert main(["live", "--ros2", "--params", str(f), "--device", "cuda"]) == 0
    assert seen == [{"device": "cuda:1"}, {"device": "cpu"}, "auto", "cuda"]
    capsys.readouterr()
    assert main(["demo", "--device", "gpu"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "socialnav: error: command line: --device: one of cpu, cuda, cuda:N or auto, not 'gpu'\n"
    )


_LIVE = {
    "frames": {"processed": 0, "costmaps": 0, "skipped": 0},
    "skipped": {},
    "tracks": 0,
    "tracking_restarts": 0,
    "fps": 0.0,
}


def test_the_command_keeps_ultralytics_offline(monkeypatch):
    import os

    for name in ("YOLO_OFFLINE", "YOLO_AUTOINSTALL"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("YOLO_VERBOSE", "true")  # what the user set stays
    assert main(["eval", "--n", "0"]) == 2
    assert os.environ["YOLO_OFFLINE"] == "1" and os.environ["YOLO_AUTOINSTALL"] == "false"
    assert os.environ["YOLO_VERBOSE"] == "true"


def test_library_messages_are_logged_one_line_each_and_quiet_silences_notes(capsys):
    import logging

    from socialnav.cli import _logging

    log = logging.getLogger("perception.backends")
    try:
        _logging(verbose=False, quiet=False)
        log.info("exporting yolov8n.pt (once)")
        log.debug("not shown")
        assert capsys.readouterr().err == "socialnav: exporting yolov8n.pt (once)\n"
        _logging(verbose=False, quiet=True)
        log.info("a note")
        log.warning("a warning")
        assert capsys.readouterr().err == "socialnav: a warning\n"
        _logging(verbose=True, quiet=False)
        log.debug("details")
        assert capsys.readouterr().err == "socialnav: details\n"
    finally:
        logging.getLogger().handlers.clear()
        logging.getLogger().setLevel(logging.WARNING)


def test_one_table_of_topic_roles():
    from bags.frames import ROLES
    from bags.reader import TopicMap
    from socialnav.cli import UserError, _parse_topics
    from socialnav.config import Config, ConfigError
    from socialnav.live.protocol import ROLE_TYPES

    assert tuple(ROLE_TYPES) == ROLES
    assert set(TopicMap.__dataclass_fields__) == {*ROLES, "odom"}  # odometry: replay reads it
    assert _parse_topics(["rgb=/cam/rgb"]) == {"rgb": "/cam/rgb"}
    with pytest.raises(UserError, match=r"ROLE in \['camera_info', 'depth', 'goal', 'rgb'"):
        _parse_topics(["odom=/odom"])  # the command line and the config refuse the same roles
    with pytest.raises(ConfigError, match="unknown role 'odom'"):
        Config.from_mapping({"topics": {"odom": "/odom"}}, "test")


def test_a_lifecycle_node_on_ros1_is_one_line(capsys):
    # refused before anything is loaded or any master is looked for
    assert main(["live", "--ros1", "--lifecycle", "managed"]) == 2
    assert capsys.readouterr().err == (
        "socialnav: error: a lifecycle (managed) node is ROS 2's: leave --lifecycle out with "
        "--ros1\n"
    )


def test_people_from_the_laser_are_asked_for_by_flag_or_key(tmp_path):
    from socialnav.cli import _config, _parser
    from socialnav.config import Config, ConfigError, read_config

    assert Config().laser_people is False  # off: chair legs look like people's
    assert Config.from_mapping({"laser_people": True}, "test").laser_people is True
    with pytest.raises(ConfigError, match="test: laser_people: true or false, not 'yes'"):
        Config.from_mapping({"laser_people": "yes"}, "test")
    params = tmp_path / "p.yaml"
    params.write_text("laser_people: true\n")
    assert read_config(params).laser_people is True
    parser = _parser()
    args = parser.parse_args(["replay", "x.bag", "--out", "o", "--laser-people"])
    assert _config(args).laser_people is True
    assert _config(parser.parse_args(["replay", "x.bag", "--out", "o"])).laser_people is False
