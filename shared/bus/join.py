"""Joining the network: no lost first publications, latched keys served once to late joiners.

Two gaps of a Zenoh client that has just connected (see docs/architecture.md, "The bus"):

- *Its first publications.* ``zenoh.open`` returns before the router has told the new session
  which subscribers exist, and until then a publisher's writes are filtered out locally
  (measured: about 4 in 10 first puts lost). ``FirstPublications`` holds what a young bus
  publishes on a publisher whose matching status is still false, and releases it in order as
  soon as the status turns true (in milliseconds), or drops it when the grace ends with nobody
  subscribed (as Zenoh would have).
- *A subscriber that joins after a once-only publication* (``Topic.latched``, e.g.
  ``vehicle/params``). The publishing bus keeps the newest sample of each latched key and
  answers queries on that key with it (``Latch``); a subscribing bus queries the key after
  declaring its subscriber. A sample can then come twice (live and as a reply) or a reply can
  be older than a live sample: ``Newest`` passes a sample only when its timestamp (the
  sender's session id and its hybrid logical clock, unique and increasing per sender) is newer
  than the last one passed for that key and sender.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

JOIN_GRACE_S = 2.0  # s after opening: the router's subscriber declarations arrive in ~1-15 ms
MAX_HELD = 256  # publications held per publisher during the grace (the newest are kept)
_POLL_S = 0.002


_GONE = "gone"


def _matching(entity: Any) -> bool | str:
    """Whether ``entity`` matches now; ``_GONE`` once it is undeclared. Another thread using
    the entity at this moment (pyo3: "Already mutably borrowed") reads as not yet."""
    try:
        status = entity.matching_status  # a Publisher's is an object, a Querier's a bool
    except RuntimeError:
        return False
    except Exception:  # zenoh.ZError: undeclared (its bus closed): nothing to wait for
        return _GONE
    return bool(getattr(status, "matching", status))


class FirstPublications:
    """Holds a young session's publications (and latch queries) until their publisher (or
    querier) matches a subscriber (or queryable)."""

    def __init__(self, grace_s: float = JOIN_GRACE_S) -> None:
        self._until = time.monotonic() + grace_s
        # entity -> what waits for it to match: (action, run it anyway when the grace ends)
        self._held: dict[Any, deque[tuple[Callable[[], Any], bool]]] = {}
        self._lock = threading.RLock()  # a put may call a local subscriber that publishes
        self._thread: threading.Thread | None = None
        self.released = 0
        self.expired = 0

    @property
    def active(self) -> bool:
        """True while publications may still be held (checked before each put)."""
        return self._until > 0.0

    def put(self, pub: Any, payload: bytes, hold: bool = True, **kwargs: Any) -> None:
        """``pub.put``, held while ``pub`` matches nobody yet (``hold=False``: put now, unless
        earlier ones wait, in order). Under this lock: the watcher reads the same publisher."""
        self.when_matching(pub, lambda: pub.put(payload, **kwargs), hold=hold)

    def when_matching(
        self, entity: Any, action: Callable[[], Any], anyway: bool = False, hold: bool = True
    ) -> None:
        """Run ``action`` now if ``entity`` matches or the grace is over, else once it matches
        (in order with what already waits for it); at the end of the grace, only if
        ``anyway``."""
        with self._lock:
            held = self._held.get(entity)
            if held is None:
                expired = time.monotonic() >= self._until
                if not hold or expired or _matching(entity) is True:
                    if expired and not self._held:
                        self._until = 0.0  # the grace is over: no more checks
                    action()
                    return
                held = self._held[entity] = deque(maxlen=MAX_HELD)
                self._start()
            held.append((action, anyway))

    def _start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._watch, name="bus-join", daemon=True)
            self._thread.start()

    def _watch(self) -> None:  # polls: a matching listener's callback could deadlock a put
        while True:
            time.sleep(_POLL_S)
            with self._lock:
                expired = time.monotonic() >= self._until
                for entity in list(self._held):
                    matched = _matching(entity)
                    if matched is _GONE:
                        self.expired += len(self._held.pop(entity))
                    elif matched or expired:
                        for action, anyway in self._held.pop(entity):
                            if not (matched or anyway):  # nobody subscribed: Zenoh would
                                self.expired += 1  # have dropped it too
                                continue
                            try:
                                action()
                                self.released += 1
                            except Exception:  # its bus closed meanwhile: never the thread
                                self.expired += 1
                if expired or not self._held:
                    if expired:
                        self._until = 0.0
                    self._thread = None
                    return

    def forget(self) -> None:
        """On close: nothing held is run after it."""
        with self._lock:
            self._held.clear()
            self._until = 0.0


@dataclass(slots=True)
class _Kept:
    payload: bytes
    encoding: zenoh.Encoding
    attachment: bytes | None
    timestamp: zenoh.Timestamp


class Latch:
    """The newest sample of each latched key this bus publishes, served to queries on it."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self._kept: dict[str, _Kept] = {}
        self._queryables: list[Any] = []
        self._lock = threading.Lock()

    def keep(
        self, key: str, payload: bytes, encoding: zenoh.Encoding, attachment: bytes | None
    ) -> zenoh.Timestamp:
        """Remember a publication; returns the timestamp to publish it with."""
        stamp = self.session.new_timestamp()
        with self._lock:
            first = key not in self._kept
            self._kept[key] = _Kept(payload, encoding, attachment, stamp)
        if first:
            self._queryables.append(
                self.session.declare_queryable(key, self._answer(key), complete=False)
            )
        return stamp

    def _answer(self, key: str) -> Any:
        def answer(query: zenoh.Query) -> None:  # Zenoh's thread
            with self._lock:
                kept = self._kept.get(key)
            try:
                if kept is not None:
                    query.reply(
                        key,
                        kept.payload,
                        encoding=kept.encoding,
                        attachment=kept.attachment,
                        timestamp=kept.timestamp,
                    )
            finally:
                query.drop()

        return answer

    def close(self) -> None:
        for q in self._queryables:
            q.undeclare()
        self._queryables.clear()


class Newest:
    """Passes a sample once: only when it is newer than the last passed for its key and sender
    (samples without a timestamp always pass)."""

    def __init__(self) -> None:
        self._last: dict[tuple[str, Any], zenoh.Timestamp] = {}
        self._lock = threading.Lock()
        self.duplicates = 0

    def admit(self, key: str, stamp: zenoh.Timestamp | None) -> bool:
        if stamp is None:
            return True
        slot = (key, stamp.get_id())
        with self._lock:
            last = self._last.get(slot)
            if last is not None and not last < stamp:
                self.duplicates += 1
                return False
            self._last[slot] = stamp
            return True
