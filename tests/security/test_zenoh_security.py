"""Credentials, TLS and the ACL against a real Zenoh router (issue #10's security items)."""

import os
import stat
import time

import pytest
import zenoh

from shared.bus import Bus, CommandFailed, ZenohSettings
from shared.messages import Accepted, Health
from shared.messages.vehicle import ArmRequest
from shared.runtime.launchfile import free_port
from shared.security.keys import KeyError_, check_private, init_keys
from shared.security.zenoh_security import client_settings, router_settings
from shared.topics import HEALTH, topic

# the ACL lets write only the keys of the topic table: a real command
ARM = topic("vehicle/cmd/arm")


@pytest.fixture(scope="module")
def keys(tmp_path_factory):
    return init_keys(tmp_path_factory.mktemp("keys"), "rovs")


@pytest.fixture
def secured_router(keys):
    endpoint = f"tls/127.0.0.1:{free_port()}"
    settings = ZenohSettings(mode="router", listen=(endpoint,), extra=router_settings(keys))
    session = zenoh.open(settings.to_config())
    yield endpoint
    session.close()


FAST_FAIL = {"connect/timeout_ms": 1500}  # a refused peer fails in 1.5 s, not the default 10


def client(keys, endpoint, identity, password=None) -> Bus:
    extra = {**client_settings(keys, identity), **FAST_FAIL}
    if password is not None:
        extra["transport/auth/usrpwd"] = {"user": identity, "password": password}
    settings = ZenohSettings(mode="client", listen=(), connect=(endpoint,), extra=extra)
    return Bus(zenoh.open(settings.to_config()), "rovs", identity)


def test_secrets_are_private(keys):
    for path in keys.directory.iterdir():
        if path.suffix in (".secret", ".key") or path.name == "passwords.txt":
            assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert stat.S_IMODE(keys.directory.stat().st_mode) == 0o700


def test_a_readable_secret_is_refused(tmp_path):
    k = init_keys(tmp_path / "k", "rovx")
    os.chmod(k.secret("surface"), 0o644)
    with pytest.raises(KeyError_, match="chmod 600"):
        check_private(k.secret("surface"))
    with pytest.raises(KeyError_, match="exist already"):
        init_keys(tmp_path / "k", "rovx")


def test_no_or_wrong_credentials_are_refused(keys, secured_router):
    with pytest.raises(zenoh.ZError):
        client(keys, secured_router, "surface", password="wrong")
    anonymous = ZenohSettings(
        mode="client",
        listen=(),
        connect=(secured_router,),
        extra={"transport/link/tls/root_ca_certificate": str(keys.ca_cert), **FAST_FAIL},
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(anonymous.to_config())


def test_tls_needs_the_vehicle_ca(keys, secured_router, tmp_path):
    other = init_keys(tmp_path / "other", "intruder")
    settings = ZenohSettings(
        mode="client",
        listen=(),
        connect=(secured_router,),
        extra={
            **client_settings(keys, "surface"),
            "transport/link/tls/root_ca_certificate": str(other.ca_cert),
            **FAST_FAIL,
        },
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(settings.to_config())


def test_logger_credentials_cannot_command_but_can_read(keys, secured_router):
    vehicle = client(keys, secured_router, "vehicle")
    surface = client(keys, secured_router, "surface")
    logger = client(keys, secured_router, "logger")
    try:
        served = []
        vehicle.serve(ARM, lambda req: (served.append(req.force), Accepted())[1])
        seen = []
        logger.subscribe(HEALTH, seen.append)
        time.sleep(0.5)
        assert surface.request(ARM, ArmRequest(force=False), timeout=2.0) == Accepted()
        with pytest.raises(CommandFailed):
            logger.request(ARM, ArmRequest(force=True), timeout=1.0)
        assert served == [False]
        vehicle.publish(HEALTH, Health(service="vehicle", state="ok"), service="vehicle")
        deadline = time.monotonic() + 3
        while not seen and time.monotonic() < deadline:
            time.sleep(0.05)
        assert seen and seen[0].service == "vehicle"
    finally:
        for b in (vehicle, surface, logger):
            b.close()
