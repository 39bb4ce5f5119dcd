"""``seapick sim render``: one deterministic frame of a seeded scene, with its ground truth."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import pytest

from shared.cli import main
from tests.conftest import REPO


def render(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "shared.cli", "sim", "render", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )


def test_the_same_seed_renders_the_same_frame_and_its_truth(tmp_path):
    a, b = tmp_path / "a.jpg", tmp_path / "b.jpg"
    first = render("top", "--seed", "3", "-o", str(a), "--truth")
    second = render("top", "--seed", "3", "-o", str(b))
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert a.read_bytes() == b.read_bytes()
    assert cv2.imread(str(a)).shape == (480, 640, 3)
    truth = json.loads(first.stdout)
    assert truth["seed"] == 3 and truth["animals"], truth
    box = truth["animals"][0]["bbox_px"]
    assert box[0] < 320 < box[2] and box[1] < 240 < box[3]  # the framed animal is in the middle
    assert main(["sim", "render", "top", "--seed", "4", "-o", str(b)]) == 0
    assert a.read_bytes() != b.read_bytes()


def test_side_view_demo_size_and_png(tmp_path, capsys):
    out = tmp_path / "side.png"
    args = [
        "side",
        "--seed",
        "2",
        "--width",
        "1280",
        "--height",
        "720",
        "-o",
        str(out),
        "--world",
        "turbidity=2",
    ]
    assert main(["sim", "render", *args]) == 0
    assert (
        cv2.imread(str(out)).shape == (720, 1280, 3)
        and "side camera, world 2" in capsys.readouterr().out
    )


@pytest.mark.parametrize(
    "args, words",
    [
        (["top", "--world", "murk=1"], "unknown world parameter"),
        (["top", "--world", "turbidity=9"], "turbidity: 9.0 is above the maximum 5.0"),
        (["top", "--animal", "999"], "not 999"),
        (["top", "--north", "1"], "give both --north and --east"),
        (["side", "-o", "frame.gif"], "must end in .jpg"),
        (["top", "--width", "10"], "width"),
    ],
)
def test_bad_options_are_refused_clearly(tmp_path, capsys, args, words):
    code = main(
        ["sim", "render", *args, *([] if "-o" in args else ["-o", str(tmp_path / "x.jpg")])]
    )
    err = capsys.readouterr().err
    assert code == 2 and words in err, err
