"""Visual servoing on the simulated stack (real processes, lockstep sim time): the simulated
arm is 30 mm off its model (``sim.arm`` ``tip_offset_m``: a mis-measured mount), so dead
reckoning would close 30 mm beside the animal; perception measures the target's offset from
the tip in the top camera (``perception/servo``) and the picker corrects until it is under
5 mm, then closes. Measured against the world's truth: the simulated world's grasp event
(``horizontal_error_m``: the gripper's axis to the animal's centre when the fingers shut)."""

from __future__ import annotations

import re

import pytest

from shared.topics import topic
from tests.foundation.stack import stop
from tests.mission.simstack import Observer, SimStack, write_mission
from tests.mission.test_scenarios import PICK_ONE, WALL_S

OFFSET_M = (0.03, 0.0, 0.0)
pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = SimStack(
        str(tmp_path_factory.mktemp("servo")), {"sim.arm": {"tip_offset_m": list(OFFSET_M)}}
    )
    s.start()
    yield s
    s.stop()


def test_servoing_converges_from_30_mm_before_closing(stack, tmp_path):
    bus = stack.bus("observer")
    obs = Observer(bus)
    offsets: list = []
    bus.subscribe(topic("perception/servo"), offsets.append)
    proc = stack.sequencer(write_mission(tmp_path, "servo", PICK_ONE))
    try:
        obs.wait(lambda: [w for w in obs.world if w.kind == "grasp"], WALL_S, "a closure")
        obs.wait(lambda: obs.summary, WALL_S, "the mission's summary")
    finally:
        stop(proc)
        bus.close()
    servos = [e.detail for e in obs.kinds("info") if e.detail.startswith("servo #")]
    assert servos, [e.detail for e in obs.events[-20:]]
    episodes = [
        tuple(float(v) for v in re.search(r": ([\d.]+) mm -> ([\d.]+) mm", d).groups())
        for d in servos
    ]
    # perception saw the arm 30 mm off, and servoing brought it under 5 mm before closing (an
    # episode the vehicle's drift defeats ends after servo_max_moves: the pick is tried again)
    assert any(first > 20.0 and last < 5.0 for first, last in episodes), servos
    measured = [m for m in offsets if m.offset_m is not None]
    assert measured and max(m.offset_m for m in measured) > 0.02
    grasps = [w for w in obs.world if w.kind == "grasp"]
    # the world's truth when the fingers shut on the animal they held: far nearer its centre than
    # the 30 mm dead reckoning would give (measured: 9 mm with the SITL-tuned twin's drift
    # between the last frame and the closure, 1.2 mm before that tuning; docs/mission.md)
    held = [g for g in grasps if g.success and g.animal_id >= 0]
    assert held and held[0].horizontal_error_m < 0.015, (
        [(g.success, g.horizontal_error_m) for g in grasps],
        servos,
    )
    assert obs.summary.placed == 1
