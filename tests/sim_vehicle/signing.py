"""Helpers of the MAVLink signing tests: a pymavlink client signing (or not) what it sends,
and "handled up to here" probes that show a command was ignored without waiting for nothing.

On one TCP connection the twin (and ArduPilot) handles messages in the order sent, so once the
ACK of a signed probe sent after an ignored command is back, the ignored command has been
handled, and answered had it been taken."""

from __future__ import annotations

from pymavlink import mavutil

from shared.security.mavlink_signing import signing_timestamp
from tests.foundation.stack import wait_for
from tests.sim_vehicle.helpers import MavClient, RunningSim

M = mavutil.mavlink
ARM = M.MAV_CMD_COMPONENT_ARM_DISARM
PROBE = M.MAV_CMD_REQUEST_MESSAGE  # a harmless command whose ACK marks "handled up to here"


def mavlink2(client: MavClient) -> None:
    """Wait until pymavlink switched ``client`` to MAVLink 2 (on the first frame it reads; the
    switch makes a new ``mav``, which would forget a signing set-up made before)."""
    wait_for(lambda: ".v20." in type(client.conn.mav).__module__, 30, what="MAVLink 2")


def unsigned_arm(client: MavClient) -> None:
    """An unsigned MAVLink 2 COMMAND_LONG arm."""
    mavlink2(client)
    client.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)


def sign(client: MavClient, key: bytes | None, link_id: int = 0) -> None:
    """Sign what ``client`` sends with ``key`` (None: send unsigned). Its reader keeps taking
    whatever arrives, signed or not (the checks under test are the twin's)."""
    mavlink2(client)
    if key is None:
        client.conn.disable_signing()
        return
    client.conn.setup_signing(
        key,
        sign_outgoing=True,
        allow_unsigned_callback=lambda mav, msg_id: True,
        initial_timestamp=signing_timestamp(),
        link_id=link_id,
    )


def probe(client: MavClient) -> None:
    """A signed-or-not REQUEST_MESSAGE(HEARTBEAT) and its ACK: everything before it is handled."""
    assert client.command(PROBE, M.MAVLINK_MSG_ID_HEARTBEAT, timeout=20.0) == M.MAV_RESULT_ACCEPTED


def arms_acked(client: MavClient) -> int:
    return sum(1 for m in client.messages["COMMAND_ACK"] if m.command == ARM)


def ready(running: RunningSim) -> None:
    """Past the AHRS start-up (the twin refuses to arm for ahrs_init_s after boot)."""
    wait_for(lambda: running.sim.t - running.sim.autopilot.boot_t > 1.5, 30, what="AHRS ready")
