"""Joining a live bus (issue 19): a fresh client's first publications are not lost, and a
subscriber that joins late gets each latched message exactly once (shared/bus/join.py).

Real sessions on the test router; every wait is for an event with a generous wall limit."""

from __future__ import annotations

import threading

from shared.bus import Bus, ZenohSettings
from shared.messages import StatusText, VehicleParams
from shared.topics import Topic, topic

PARAMS = topic("vehicle/params")  # latched
STATUSTEXT = topic("vehicle/statustext")  # same QoS class and publisher: a fence behind it
WAIT_S = 20.0
LATCHED = Topic("test/latched/{name}", VehicleParams, qos="log", latched=True)
NAMES = ("a", "b", "c")
JOINERS = 12
FRESH_CLIENTS = 12  # without the hold about 4 in 10 first puts were lost: all 12 never came


class Inbox:
    def __init__(self) -> None:
        self.items: list = []
        self.cond = threading.Condition()

    def __call__(self, msg, key: str | None = None) -> None:
        with self.cond:
            self.items.append(msg if key is None else (msg, key))
            self.cond.notify_all()

    def wait_for(self, pred) -> list:
        with self.cond:
            assert self.cond.wait_for(lambda: pred(self.items), WAIT_S), self.items
            return list(self.items)


def params(n: int) -> VehicleParams:
    return VehicleParams(stamp_ns=n, params={"N": float(n)}, expected=1, complete=True)


def fresh(router: str, service: str) -> Bus:
    return Bus.open("rov1", service, ZenohSettings(connect=(router,)))


def test_a_fresh_clients_first_publication_reaches_an_existing_subscriber(router, bus_factory):
    inbox = Inbox()
    bus_factory("listener").subscribe(STATUSTEXT, inbox)
    for n in range(FRESH_CLIENTS):
        client = fresh(router, f"fresh{n}")
        try:  # publishes at once: the router has not yet told it who subscribes
            client.publish(
                STATUSTEXT,
                StatusText(stamp_ns=n, severity=6, severity_name="INFO", text=f"hello {n}"),
            )
            inbox.wait_for(lambda items, n=n: any(m.stamp_ns == n for m in items))
        finally:
            client.close()
    assert [m.stamp_ns for m in inbox.items] == list(range(FRESH_CLIENTS))


def test_a_late_subscriber_gets_each_latched_message_once(bus_factory):
    vehicle = bus_factory("vehicle")
    for n, name in enumerate(NAMES):  # once each, before anybody subscribes
        vehicle.publish(LATCHED, params(n), name=name)
    vehicle.publish(PARAMS, params(99))
    inbox, params_inbox, fence = Inbox(), Inbox(), Inbox()
    joiner = bus_factory("joiner")
    joiner.subscribe(STATUSTEXT, fence)
    subs = [joiner.subscribe(LATCHED, inbox, with_key=True), joiner.subscribe(PARAMS, params_inbox)]
    inbox.wait_for(lambda items: len(items) >= len(NAMES))
    assert all(sub.caught_up.wait(WAIT_S) for sub in subs), "the latch query never finished"
    vehicle.publish(STATUSTEXT, StatusText(stamp_ns=1, severity=6, severity_name="INFO", text="f"))
    fence.wait_for(lambda items: items)  # after every live sample; the queries are done
    got = sorted((key.rsplit("/", 1)[1], m.stamp_ns) for m, key in inbox.items)
    assert got == [(name, n) for n, name in enumerate(NAMES)]
    assert [m.stamp_ns for m in params_inbox.items] == [99]


def test_a_subscriber_joining_while_it_is_published_gets_no_duplicate(bus_factory):
    """Each joiner subscribes (and queries the latch) while the vehicle publishes: a sample can
    come live and in the reply; it is passed once, and never an older one after a newer."""
    vehicle = bus_factory("vehicle")
    vehicle.publish(PARAMS, params(1))
    joiners = []
    for n in range(2, 2 + JOINERS):
        inbox, fence = Inbox(), Inbox()
        bus = bus_factory(f"joiner{n}")
        bus.subscribe(STATUSTEXT, fence)
        sub = bus.subscribe(PARAMS, inbox)
        vehicle.publish(PARAMS, params(n))
        joiners.append((n, sub, inbox, fence))
    for n, sub, inbox, fence in joiners:
        assert sub.caught_up.wait(WAIT_S), "the latch query never finished"
        vehicle.publish(STATUSTEXT, StatusText(stamp_ns=n, severity=6, severity_name="INFO",
                                               text="fence"))  # fmt: skip
        fence.wait_for(lambda items, n=n: any(m.stamp_ns == n for m in items))
        got = [m.stamp_ns for m in inbox.items]  # the fence came after every live sample
        assert got, f"joiner {n} got nothing"
        assert len(got) == len(set(got)), f"joiner {n} got duplicates: {got}"
        assert got == sorted(got), f"joiner {n} got an older message after a newer: {got}"
        assert sub.newest is not None


def test_a_subscriber_that_joins_after_the_only_publication_gets_it(bus_factory):
    vehicle = bus_factory("vehicle")
    vehicle.publish(PARAMS, params(7))
    inbox = Inbox()
    sub = bus_factory("logger").subscribe(PARAMS, inbox)
    assert inbox.wait_for(lambda items: items)[0].params == {"N": 7.0}
    assert sub.caught_up.wait(WAIT_S)  # published before we subscribed: the query is all
    assert [m.stamp_ns for m in inbox.items] == [7]
