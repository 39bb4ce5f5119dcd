"""The time a recorder (the logger, the launcher's history) stamps a sample with.

In a lockstep simulation that is the sim time of the step its sender published it in (the
sender's tick, carried in the sample's attachment: shared/runtime/lockstep.py), as rosbag2
stamps with ``use_sim_time``: a dive is logged on its own timeline, and two runs of one seed
log every sample at the same time. Everywhere else (a real vehicle, a paced or free-running
clock) it is the wall time of arrival, as before.

Fed from Zenoh's thread: ``on_clock`` with each ``sim/clock`` payload (it learns the tick
length and origin), ``of`` with each sample's attachment.
"""

from __future__ import annotations

import os
import time
from typing import Any

from shared.messages import Clock, DecodeError, decode
from shared.runtime.lockstep import ENV_EPOCH, ENV_PARTICIPANTS, decode_stamp


class LogTime:
    def __init__(self, epoch_ns: int | None = None) -> None:
        """``epoch_ns``: the sim time of tick 0 when the launch is lockstep (by default from
        the launcher's environment; 0: not a lockstep launch)."""
        if epoch_ns is None:
            lockstep = bool(os.environ.get(ENV_PARTICIPANTS, ""))
            epoch_ns = int(os.environ.get(ENV_EPOCH, "0") or 0) if lockstep else 0
        self.epoch_ns = epoch_ns
        self.origin_ns = epoch_ns  # the sim time of tick 0
        self.tick_ns = 0  # 0: not (yet) in lockstep
        self.last_ns = 0  # the newest tick's time: for samples from outside the lockstep

    @property
    def lockstep(self) -> bool:
        return self.tick_ns > 0

    def on_clock(self, payload: bytes) -> None:
        try:
            clock = decode(payload, Clock)
        except DecodeError:
            return
        if clock.lockstep and clock.tick_ns > 0:
            self.tick_ns = clock.tick_ns
            self.origin_ns = clock.stamp_ns - clock.tick * clock.tick_ns
            self.last_ns = max(self.last_ns, clock.stamp_ns)

    def of(self, attachment: bytes | None) -> int:
        """The log time of a sample with this attachment, received now."""
        stamp = decode_stamp(attachment)
        if self.tick_ns > 0:
            if stamp is not None:
                return self.origin_ns + stamp[0][0] * self.tick_ns
            return self.last_ns  # from a sender outside the lockstep (a CLI, the launcher)
        if self.epoch_ns:  # a lockstep launch before its first tick reached us: tick 0
            return self.epoch_ns
        return time.time_ns()

    def of_sample(self, sample: Any) -> int:
        """``of`` for a Zenoh sample (its attachment, if any)."""
        attachment = sample.attachment
        return self.of(attachment.to_bytes() if attachment is not None else None)

    def now(self) -> int:
        """Now on this timeline: the newest tick's time in lockstep, else the wall time."""
        if self.tick_ns > 0:
            return self.last_ns
        return self.epoch_ns or time.time_ns()
