"""MAVLink 2 signing on the twin, over real TCP: with a key it ignores unsigned and wrongly
signed messages (an unsigned COMMAND_LONG arm gets no COMMAND_ACK and the vehicle stays
disarmed), takes signed ones, signs what it sends; SETUP_SIGNING turns signing on and off.

Absence is shown by order, not by waiting: on one TCP connection the twin handles messages in
the order sent, so once the ACK of a signed probe sent after the ignored command is back, the
ignored command has been handled (and answered, had it been taken)."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from shared.runtime.launchfile import free_port
from shared.security.mavlink_signing import (
    accept_unsigned,
    new_key,
    setup_signing_message,
    write_key,
)
from tests.sim_vehicle.helpers import MavClient, RunningSim
from tests.sim_vehicle.signing import arms_acked, probe, ready, sign, unsigned_arm

M = mavutil.mavlink


@pytest.fixture
def keyed(tmp_path):
    key = new_key()
    path = write_key(tmp_path / "mavlink.key", key)
    endpoint = f"127.0.0.1:{free_port()}"
    running = RunningSim(f"tcpin:{endpoint}", speed=2.0, mavlink_signing_key_file=str(path))
    client = MavClient(f"tcp:{endpoint}")
    yield running, client, key
    client.close()
    running.close()


def test_unsigned_arm_is_ignored_and_signed_arm_is_taken(keyed):
    running, client, key = keyed
    ready(running)
    client.heartbeats(0.5)
    # unsigned: no ACK, still disarmed (the signed probe after it is answered)
    sign(client, None)
    unsigned_arm(client)
    sign(client, key, link_id=1)
    probe(client)
    assert arms_acked(client) == 0
    assert not running.sim.autopilot.armed
    assert running.vehicle.gcs.counters["rx_signing_rejected"] >= 1
    # what the twin sends is signed
    hb = client.wait("HEARTBEAT", timeout=20.0)
    assert hb.get_signed() and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED == 0
    # signed: taken
    assert client.arm() == M.MAV_RESULT_ACCEPTED
    assert running.sim.autopilot.armed


def test_a_wrong_key_is_ignored_too(keyed):
    running, client, key = keyed
    ready(running)
    client.heartbeats(0.5)
    rejected = running.vehicle.gcs.counters["rx_signing_rejected"]
    sign(client, new_key(), link_id=2)
    unsigned_arm(client)
    sign(client, key, link_id=3)
    probe(client)
    assert arms_acked(client) == 0
    assert not running.sim.autopilot.armed
    assert running.vehicle.gcs.counters["rx_signing_rejected"] > rejected


def test_radio_status_is_the_only_message_taken_unsigned():
    assert accept_unsigned(None, M.MAVLINK_MSG_ID_RADIO_STATUS)
    assert not accept_unsigned(None, M.MAVLINK_MSG_ID_COMMAND_LONG)
    assert not accept_unsigned(None, M.MAVLINK_MSG_ID_HEARTBEAT)


def test_setup_signing_turns_signing_on_and_an_all_zero_key_off():
    endpoint = f"127.0.0.1:{free_port()}"
    running = RunningSim(f"tcpin:{endpoint}", speed=2.0)
    client = MavClient(f"tcp:{endpoint}")
    try:
        ready(running)
        client.heartbeats(0.5)
        probe(client)  # unsigned is fine before
        key = new_key()
        client.mav.send(setup_signing_message(key, 1, 1))
        # from now on unsigned is ignored: an unsigned arm, then a signed probe
        unsigned_arm(client)
        sign(client, key, link_id=1)
        probe(client)
        assert arms_acked(client) == 0 and not running.sim.autopilot.armed
        # the all-zero key with timestamp 0 (sent signed, as it must be) turns it off
        client.mav.setup_signing_send(1, 1, [0] * 32, 0)
        sign(client, None)
        probe(client)
        assert running.sim.autopilot.armed is False
        assert client.arm() == M.MAV_RESULT_ACCEPTED
    finally:
        client.close()
        running.close()
