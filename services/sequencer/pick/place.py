"""Placing (the ``place`` state): what the gripper holds into the basket."""

from __future__ import annotations

from typing import TYPE_CHECKING

from services.sequencer.checks import MissionError
from services.sequencer.pick.verify import learn_empty_gripper

if TYPE_CHECKING:
    from services.sequencer.pick.picker import Picker


async def place(p: Picker) -> bool:
    rov, rt = p.rov, p.rov.runtime
    held = rov.holding
    if held is None:
        raise MissionError("place: the gripper holds nothing")
    p.step("place", f"{held.species} #{held.id} into the basket", held.id)
    p.arm_busy = True
    try:
        await p.park()
        await rov.arm.grip("open")
    finally:
        p.arm_busy = False
    rov.holding = None
    rov.basket.add(held.species)
    rt.record.counts.placed += 1
    await learn_empty_gripper(p)  # the basket behind the gripper has changed
    rt.record.species_placed[held.species] = rt.record.species_placed.get(held.species, 0) + 1
    rt.event(
        "place",
        species=held.species,
        target_id=held.id,
        detail=f"#{held.id} in the basket ({rov.basket.count}/{rov.basket.capacity})",
    )
    return True
