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
    servos = [e for e in obs.kinds("info") if e.detail.startswith("servo #")]
    assert servos, [e.detail for e in obs.events[-20:]]
    first, last = (
        float(v) for v in re.search(r": ([\d.]+) mm -> ([\d.]+) mm", servos[0].detail).groups()
    )
    assert first > 20.0 and last < 5.0, servos[0].detail  # perception saw the arm 30 mm off
    measured = [m for m in offsets if m.offset_m is not None]
    assert measured and max(m.offset_m for m in measured) > 0.02
    grasp = [w for w in obs.world if w.kind == "grasp"][0]
    # the world's truth: the gripper's axis within 5 mm of the animal's centre when it shut
    assert grasp.animal_id >= 0 and grasp.horizontal_error_m < 0.005, grasp
    assert obs.summary.placed == 1
