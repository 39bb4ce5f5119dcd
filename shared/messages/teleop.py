"""Messages of the teleop domain: the control lease and each surface station's status.

One station at a time holds the control lease and streams ``vehicle/manual``; the holder
publishes ``LeaseState`` on ``teleop/lease``. Another station takes over only by sending a
``LeaseRequest`` (``handover``) to the holder's ``teleop/<station>/lease``; the holder shows
it, goes neutral and publishes the new state. Epochs only grow: the state with the highest
epoch wins (on a tie, a holder beats none and the smaller station id wins).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message, StampNs

__all__ = ["LeaseReply", "LeaseRequest", "LeaseState", "TeleopStatus"]

# a station id is one key segment: it is used in teleop/<station>/...
StationId = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{1,64}$")]
TeleopMode = Literal["vehicle", "arm"]
Vec3 = tuple[float, float, float]


class LeaseState(Message):
    """Who holds the control lease (``holder``; empty: nobody), published by the holder at
    2 Hz and by any station that changes it (a hand-over, a release)."""

    holder: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{0,64}$")] = ""
    epoch: Annotated[int, msgspec.Meta(ge=0)] = 0
    since_ns: StampNs = 0  # when this holder got it
    previous: str = ""  # the holder before
    reason: Annotated[str, msgspec.Meta(max_length=200)] = ""
    publisher: str = ""  # the station that published this sample


class LeaseRequest(Message, forbid_unknown_fields=True):
    """A request to one station's ``teleop/<station>/lease``.

    - ``take``: that station takes control (asks the holder for a hand-over, or acquires a
      vacant lease);
    - ``handover``: sent by a station to the holder: give the lease to ``requester``;
    - ``release``: the holder gives the lease up (nobody drives).
    """

    action: Literal["take", "handover", "release"]
    requester: StationId = "cli"
    reason: Annotated[str, msgspec.Meta(max_length=200)] = ""


class LeaseReply(Message):
    """The lease after a request."""

    holder: str
    epoch: Annotated[int, msgspec.Meta(ge=0)]
    detail: str = ""


class TeleopStatus(Message):
    """One surface station's state (``teleop/<station>/status``, 2 Hz and on change)."""

    station: str
    holds_lease: bool = False
    mode: TeleopMode = "vehicle"
    input: Literal["sdl", "keyboard", "none"] = "none"
    input_name: str = ""  # the pad's name as SDL reports it
    input_connected: bool = False
    # after a (re)connect the sticks are ignored until they have been centred
    recentre_required: bool = False
    gain: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.5
    camera: str = ""  # the camera shown large on the page
    manual: tuple[int, int, int, int] = (0, 0, 500, 0)  # last x, y, z, r sent
    arm_target_m: Vec3 | None = None  # gripper target, arm_mount frame
    arm_target_clamped: bool = False  # the sticks pushed the target to the workspace edge
    gripper: Literal["", "open", "closed"] = ""
    last_action: str = ""
    last_error: str = ""
    page_url: str = ""


def outranks(a: LeaseState, b: LeaseState) -> bool:
    """Whether lease state ``a`` supersedes ``b``: the higher epoch; on a tie a holder beats
    none and the smaller station id wins. Every station (and the vehicle, to check who may
    drive) applies this same rule, so they settle on one holder."""
    if a.epoch != b.epoch:
        return a.epoch > b.epoch
    if bool(a.holder) != bool(b.holder):
        return bool(a.holder)
    return a.holder < b.holder
