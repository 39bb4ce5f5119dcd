"""What a dive log attaches and says about where it came from (files read, nothing else)."""

from services.logger.provenance import calibration_metadata, collect, git_commit, launch_references
from tests.foundation.stack import REPO


def test_the_launch_file_its_config_files_and_the_calibration_are_attached(tmp_path):
    (tmp_path / "missions").mkdir()
    (tmp_path / "missions" / "survey.py").write_text("# a mission\n")
    (tmp_path / "arm.toml").write_text('format = "seapick.calibration/1"\n[bending]\npoints = 3\n')
    launch = tmp_path / "dive.toml"
    launch.write_text(
        '[services.sequencer]\nmission = "missions/survey.py"\n'
        '[services.manipulator]\ncalibration = "arm.toml"\nport = "/dev/ttyUSB0"\n'
        '[services.camera]\nsource = "gone.mp4"\n'
    )
    assert launch_references(str(launch)) == [
        ("services.sequencer.mission", str(tmp_path / "missions" / "survey.py")),
        ("services.manipulator.calibration", str(tmp_path / "arm.toml")),
    ]
    attachments, records, problems = collect(
        str(launch), str(tmp_path / "arm.toml"), [str(tmp_path / "missing.txt")]
    )
    names = [a.name for a in attachments]
    assert names == [
        "launch/dive.toml",
        "calibration/arm.toml",
        "config/services.sequencer.mission/survey.py",
        "config/services.manipulator.calibration/arm.toml",
    ]
    assert (
        attachments[0].media_type == "application/toml"
        and attachments[0].data == launch.read_bytes()
    )
    assert records["seapick.calibration"]["format"] == "seapick.calibration/1"
    assert records["seapick.calibration"]["bending.points"] == "3"
    assert problems == [f"attach {tmp_path / 'missing.txt'}: No such file or directory"]


def test_bad_files_are_named_not_fatal(tmp_path):
    assert launch_references(str(tmp_path / "nope.toml")) == []
    bad = tmp_path / "bad.toml"
    bad.write_text("[unclosed\n")
    assert launch_references(str(bad)) == []
    meta = calibration_metadata("x.toml", b"\xff\xfe")
    assert meta["error"].startswith("not TOML") and len(meta["sha256"]) == 64
    assert len(git_commit(REPO)) in (0, 40) and git_commit(tmp_path) == ""
