"""How perception judges a grasp (pure rules, then the three steps of judge_grasp over its own
frames): the spot on the seabed, the view between the fingers, a stone held."""

import asyncio

import numpy as np
import pytest

from services.perception.grasp import GraspRules, grasp_taken, looks_like_stone, spot_verdict
from services.perception.judging import GraspJudge
from shared.bus import Reject
from shared.messages import Detection, JudgeGrasp, Targets

R = GraspRules()


def test_the_spot_is_there_gone_or_unclear():
    assert spot_verdict(R.seen_again, 0) == "there"
    assert spot_verdict(R.seen_again - 1, 7) == "gone"  # one stray detection on the sand
    assert spot_verdict(0, 1) == "unclear" and spot_verdict(0, 0) == "unclear"


def test_an_animal_still_at_the_spot_outweighs_a_changed_view_unless_the_gripper_is_full():
    # an empty gripper once changed the view by 19 in a sim dive
    assert not grasp_taken(19.0, "there")
    assert not grasp_taken(None, "there")
    assert grasp_taken(R.full_change + 10, "there")  # a neighbour lies there


def test_gone_from_the_seabed_is_held_unless_the_gripper_looks_empty():
    assert grasp_taken((R.held_change + R.empty_change) / 2, "gone")
    assert grasp_taken(None, "gone")
    assert not grasp_taken(R.empty_change - 2, "gone")  # nudged away, not held


@pytest.mark.parametrize("diff, taken", [(None, False), (R.empty_change, False),
                                         (R.held_change, True)])  # fmt: skip
def test_an_unclear_spot_leaves_it_to_the_view(diff, taken):
    assert grasp_taken(diff, "unclear") is taken


# -- patches (6 x 6 BGR, flat): the empty gripper over the sand, and what it may hold --------
SAND = [150, 170, 180]  # BGR
STONE = [100, 104, 103]  # grey, mid-bright
URCHIN = [60, 20, 55]  # purple, dark
SCALLOP = [130, 170, 205]  # cream


def patch(colour, held_px=24):
    px = [SAND] * 36
    for i in range(held_px):
        px[i] = colour
    return [v for p in px for v in p]


def test_a_grey_mid_bright_catch_is_a_stone_and_an_animal_is_not():
    empty = np.asarray(patch(SAND), float)
    assert looks_like_stone(np.asarray(patch(STONE), float), empty)
    assert not looks_like_stone(np.asarray(patch(URCHIN), float), empty)
    assert not looks_like_stone(np.asarray(patch(SCALLOP), float), empty)
    assert not looks_like_stone(empty, empty)  # nothing held
    assert not looks_like_stone(np.asarray(patch(STONE, held_px=2), float), empty)  # a speck


class Clock:
    """Sim time that a frame source advances."""

    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t

    async def sleep(self, s: float) -> None:
        self.t += s
        await asyncio.sleep(0)


def frames(clock, gripper, seabed, start_ns):
    """A frame source: ``gripper`` the patch, ``seabed`` whether the animal lies at the spot."""
    out = []
    for i in range(12):
        dets = (
            [Detection(species="urchin", confidence=0.9, box_px=(0, 0, 5, 5), center_px=(2, 2),
                       position_ned_m=(1.0, 2.02, 10.0), position_base_link_m=(0.3, 0.0, 0.4))]
            if seabed
            else []
        )  # fmt: skip
        out.append(
            Targets(stamp_ns=start_ns + i * 200_000_000, camera="top", gripper_patch=gripper,
                    detections=dets)
        )  # fmt: skip
    return out


def judge_grasp(held, seabed):
    """The three steps: learn the empty gripper, look at the closed one, look at the spot."""
    clock = Clock()
    published = []
    buf = []
    judge = GraspJudge(clock, buf, R, published.append)

    async def run():
        t0 = int(clock.now() * 1e9)
        buf[:] = frames(clock, patch(SAND), False, t0)
        await judge.handle(JudgeGrasp(step="reference", after_ns=t0, frames=2))
        buf[:] = frames(clock, patch(held), False, t0 + 3 * 10**9)
        look = await judge.handle(JudgeGrasp(step="gripper", track_id=7, after_ns=t0 + 3 * 10**9))
        if look.verdict == "stone":
            return look
        buf[:] = frames(clock, patch(SAND), seabed, t0 + 6 * 10**9)
        return await judge.handle(
            JudgeGrasp(step="spot", track_id=7, species="urchin", spot_ned_m=(1.0, 2.0),
                       after_ns=t0 + 6 * 10**9, frames=8)
        )  # fmt: skip

    verdict = asyncio.run(run())
    assert published == [verdict] and verdict.track_id == 7
    return verdict


def test_the_verdicts_held_missed_and_stone():
    held = judge_grasp(URCHIN, seabed=False)
    assert held.verdict == "held" and held.confidence >= 0.9 and held.view_change > R.full_change
    assert held.spot_frames >= 2 and held.spot_seen == 0
    missed = judge_grasp(SAND, seabed=True)
    assert missed.verdict == "missed" and missed.spot_seen == R.seen_again
    assert missed.view_change == 0.0 and "still on the seabed" in missed.detail
    stone = judge_grasp(STONE, seabed=False)
    assert stone.verdict == "stone" and stone.step == "gripper"


def test_a_spot_step_without_a_spot_is_refused():
    judge = GraspJudge(Clock(), [], R)
    with pytest.raises(Reject, match="needs spot_ned_m or spot_base_link_m"):
        asyncio.run(judge.handle(JudgeGrasp(step="spot")))
