"""Slows down token guessing: per client address, wrong tokens past a few earn a wait.

After ``allowed`` wrong tokens (POST /login, a bearer header, the cookie, the telemetry
socket's ?token=) an address must wait before its next attempt is even looked at: 1 s,
then twice as long after each further wrong token, up to ``MAX_WAIT_S``. While it waits it
gets 429 with ``Retry-After``. Failures older than ``FORGET_AFTER_S`` are forgotten.

A sign-in with the operator token clears the address's record: whoever knows it has
nothing left to guess. A viewer token does not, or a viewer could keep guessing for the
operator's between its own successes.

The emergency stop is never held back (deps.py exempts it): a valid token on it always
passes. The trade-off: a throttled address can still test tokens there, as fast as the
server answers; generated tokens are 192-bit, so that is no practical guessing path, but a
short configured token is. Addresses behind one NAT, proxy or loopback share a record: a
local process that guesses delays the operator's sign-in on the same machine (not the stop).

Memory is bounded: at most ``MAX_ADDRESSES`` records, the least recently failed dropped first.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

from app.errors import AppError

FIRST_WAIT_S = 1.0
MAX_WAIT_S = 300.0
FORGET_AFTER_S = 900.0
MAX_ADDRESSES = 10_000


class TooManyFailuresError(AppError):
    status = 429
    title = "Too many failed sign-ins"

    def __init__(self, wait_s: float) -> None:
        seconds = max(1, math.ceil(wait_s))
        super().__init__(
            f"too many failed sign-ins from this address: wait {seconds} s before trying again",
            retry_after_s=seconds,
        )
        self.headers = {"Retry-After": str(seconds)}


@dataclass
class _Record:
    failures: int = 0
    last_failure_s: float = 0.0
    blocked_until_s: float = 0.0


class FailureThrottle:
    """Thread-safe: the async dependencies and the threaded login handler share it."""

    def __init__(self, allowed: int) -> None:
        self.allowed = allowed
        self._now = time.monotonic
        self._lock = threading.Lock()
        self._records: OrderedDict[str, _Record] = OrderedDict()

    def check(self, address: str) -> None:
        """Raise TooManyFailuresError while ``address`` must wait."""
        now = self._now()
        with self._lock:
            record = self._records.get(address)
            if record is not None and record.blocked_until_s > now:
                raise TooManyFailuresError(record.blocked_until_s - now)

    def failed(self, address: str) -> None:
        now = self._now()
        with self._lock:
            record = self._records.pop(address, None) or _Record()
            if now - record.last_failure_s > FORGET_AFTER_S:
                record = _Record()
            record.failures += 1
            record.last_failure_s = now
            over = record.failures - self.allowed
            if over >= 0:
                record.blocked_until_s = now + min(MAX_WAIT_S, FIRST_WAIT_S * 2.0 ** min(over, 30))
            self._records[address] = record  # most recent last: the oldest are dropped first
            while len(self._records) > MAX_ADDRESSES:
                self._records.popitem(last=False)

    def forget(self, address: str) -> None:
        with self._lock:
            self._records.pop(address, None)


_create_lock = threading.Lock()


def throttle_of(state: object, allowed: int) -> FailureThrottle:
    """The app's one throttle, kept on ``app.state`` (made on first use)."""
    throttle: FailureThrottle | None = getattr(state, "auth_throttle", None)
    if throttle is None:
        with _create_lock:
            throttle = getattr(state, "auth_throttle", None)
            if throttle is None:
                throttle = FailureThrottle(allowed)
                state.auth_throttle = throttle  # type: ignore[attr-defined]
    return throttle
