"""Messages of the tether domain: the surface proving it is alive, and what the vehicle makes of it.

The surface station (teleop) publishes a ``SurfaceHeartbeat`` on ``teleop/<station>/heartbeat``
a few times a second. The vehicle service judges the tether by their age (wall time: the tether
lives in real time) and publishes its verdict and the tether-loss policy's action as
``TetherState`` on ``vehicle/tether``; the manipulator holds or vents the arm on it.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message

__all__ = ["SurfaceHeartbeat", "TetherState"]

# "waiting": no surface heard yet (the policy is not armed unless require_surface);
# "linked": a surface heartbeat is fresh; "lost": none for tether_timeout_s
TetherLink = Literal["waiting", "linked", "lost"]
# what the vehicle does about it: nothing, hold depth, or surface
TetherAction = Literal["none", "hold", "surface"]
TetherPolicyName = Literal["hold_then_surface", "hold", "surface"]
NonNegative = Annotated[float, msgspec.Meta(ge=0.0)]


class SurfaceHeartbeat(Message):
    """A surface station is alive (``teleop/<station>/heartbeat``, at its status rate)."""

    station: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{1,64}$")]
    seq: Annotated[int, msgspec.Meta(ge=0)] = 0
    period_s: Annotated[float, msgspec.Meta(gt=0.0, le=60.0)] = 0.5


class TetherState(Message):
    """The vehicle's view of the tether and its policy (``vehicle/tether``, 2 Hz and on change)."""

    link: TetherLink = "waiting"
    action: TetherAction = "none"
    policy: TetherPolicyName = "hold_then_surface"
    station: str = ""  # the surface station heard last
    heartbeat_age_s: NonNegative | None = None  # wall time since its last heartbeat
    lost_for_s: NonNegative | None = None  # service-clock time since the tether was lost
    surface_in_s: NonNegative | None = None  # hold_then_surface: until SURFACE is commanded
    # whether the service sends ArduSub what counts as a live GCS (HEARTBEAT, MANUAL_CONTROL)
    gcs_heartbeat: bool = True
    losses: Annotated[int, msgspec.Meta(ge=0)] = 0
    reason: str = ""
