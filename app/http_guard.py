"""uvicorn's httptools protocol with deadlines and a bound on slow connections.

uvicorn times out idle keep-alive connections but not a request still arriving: 1,000
connections that sent half their headers, plus 50 trickling a body, stayed open for 60 s,
and at a 1,024-file limit 1,100 of them kept ``POST /estop`` out. Here:

- a connection has ``header_timeout_s`` to send a request's headers (from its opening, or
  from the end of its previous response), and a request ``body_timeout_s`` for its body
  (408 when nothing was answered yet); then it is closed;
- at most ``max_waiting`` connections may be waiting for headers (idle keep-alive ones
  included). A new connection past that closes the *oldest* waiting one: a flood of slow
  or idle connections churns through itself, and a fresh client that sends its request at
  once (the emergency stop) is always let in and answered;
- at most ``max_connections`` connections in all (the file limit less a reserve, when that
  is lower): past it a new connection closes the oldest slow one (waiting for headers,
  else still sending a body), or, when every connection is busy with a request being
  answered or a WebSocket, is closed itself.

Start with ``python -m app`` (app/__main__.py builds the class from the settings), or
``uvicorn --http app.http_guard:GuardedHttpToolsProtocol`` for the default limits.
"""

from __future__ import annotations

import asyncio
import logging
import resource
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, ClassVar

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol
from uvicorn.server import ServerState

log = logging.getLogger("uvicorn.error")
FILES_RESERVED = 128  # the run database, the plan workers' pipes, the scene, logs
_TIMED_OUT = (
    b"HTTP/1.1 408 Request Timeout\r\ncontent-type: application/problem+json\r\n"
    b"connection: close\r\ncontent-length: %d\r\n\r\n%s"
)


@dataclass(frozen=True)
class HttpLimits:
    header_timeout_s: float = 10.0
    body_timeout_s: float = 30.0
    max_connections: int = 1000
    max_waiting: int = 200


class _Waiting:
    """One server's slow connections, oldest first: those waiting for a request's headers
    (``connections``), and those still sending a body (``receiving``)."""

    def __init__(self) -> None:
        self.connections: OrderedDict[GuardedHttpToolsProtocol, None] = OrderedDict()
        self.receiving: OrderedDict[GuardedHttpToolsProtocol, None] = OrderedDict()
        self.evicted = 0

    def add(self, connection: GuardedHttpToolsProtocol, max_waiting: int) -> None:
        self.connections.pop(connection, None)
        self.connections[connection] = None
        while len(self.connections) > max_waiting:
            self.evict_oldest()

    def evict_oldest(self, *, receiving_too: bool = False) -> bool:
        """Close the oldest waiting connection (else, if asked, the oldest still sending a
        body); False when there is none."""
        for group in (self.connections, self.receiving) if receiving_too else (self.connections,):
            if group:
                oldest, _ = group.popitem(last=False)
                self.evicted += 1
                oldest.close_quietly()
                return True
        return False

    def receive(self, connection: GuardedHttpToolsProtocol) -> None:
        self.connections.pop(connection, None)
        self.receiving[connection] = None

    def discard(self, connection: GuardedHttpToolsProtocol) -> None:
        self.connections.pop(connection, None)
        self.receiving.pop(connection, None)


_WAITING: weakref.WeakKeyDictionary[ServerState, _Waiting] = weakref.WeakKeyDictionary()


def waiting_of(server_state: ServerState) -> _Waiting:
    waiting = _WAITING.get(server_state)
    if waiting is None:  # protocols are made on the event loop's thread only
        waiting = _WAITING[server_state] = _Waiting()
    return waiting


class GuardedHttpToolsProtocol(HttpToolsProtocol):
    limits: ClassVar[HttpLimits] = HttpLimits()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._waiting = waiting_of(self.server_state)
        self._timer: asyncio.TimerHandle | None = None

    # -- the deadlines ---------------------------------------------------------------

    def _arm(self, seconds: float, on_expiry: Any) -> None:
        self._disarm()
        self._timer = self.loop.call_later(seconds, on_expiry)

    def _disarm(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _wait_for_headers(self) -> None:
        self._waiting.add(self, self.limits.max_waiting)
        self._arm(self.limits.header_timeout_s, self.close_quietly)

    def close_quietly(self) -> None:
        self._disarm()
        self._waiting.discard(self)
        if self.transport is not None and not self.transport.is_closing():
            self.transport.close()

    def _body_timed_out(self) -> None:
        self._timer = None
        cycle = self.cycle
        if cycle is not None and not cycle.response_started and not self.transport.is_closing():
            detail = (
                b'{"type":"about:blank","title":"Request timeout","status":408,"detail":'
                b'"the request body did not arrive within %.0f s"}' % self.limits.body_timeout_s
            )
            self.transport.write(_TIMED_OUT % (len(detail), detail))
        self.close_quietly()

    # -- uvicorn's protocol and parser callbacks -------------------------------------

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        if len(self.connections) > self.limits.max_connections and not (
            self._waiting.evict_oldest(receiving_too=True)
        ):
            self.close_quietly()  # every connection is busy with a request: no room
            return
        self._wait_for_headers()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        self._waiting.discard(self)
        super().connection_lost(exc)

    def on_message_begin(self) -> None:
        super().on_message_begin()
        if self not in self._waiting.connections and self._timer is None:
            self._wait_for_headers()  # a request pipelined behind one being answered

    def on_headers_complete(self) -> None:
        self._waiting.discard(self)
        self._disarm()
        super().on_headers_complete()
        if self.parser.should_upgrade():
            return  # a WebSocket: its own protocol takes the connection over
        has_body = any(
            (name == b"content-length" and value.strip() not in (b"", b"0"))
            or name == b"transfer-encoding"
            for name, value in self.headers
        )
        if has_body:
            self._waiting.receive(self)
            self._arm(self.limits.body_timeout_s, self._body_timed_out)

    def on_message_complete(self) -> None:
        self._disarm()
        self._waiting.discard(self)
        super().on_message_complete()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing() and (self.cycle is None or self.cycle.response_complete):
            self._wait_for_headers()  # keep-alive: the next request has its own deadline

    def handle_websocket_upgrade(self) -> None:
        self._disarm()
        self._waiting.discard(self)
        super().handle_websocket_upgrade()


def guarded_protocol(limits: HttpLimits) -> type[GuardedHttpToolsProtocol]:
    """The protocol class with these limits (uvicorn makes one instance per connection)."""
    return type("GuardedHttpToolsProtocol", (GuardedHttpToolsProtocol,), {"limits": limits})


def raise_file_limit() -> int:
    """Raise this process's soft limit on open files to the hard limit; the limit now."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard == resource.RLIM_INFINITY or soft < hard:
        target = hard if hard != resource.RLIM_INFINITY else max(soft, 65536)
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError) as exc:
            log.warning("could not raise the open-file limit from %d to %d: %s", soft, hard, exc)
    return soft


def limits_for_file_limit(wanted: HttpLimits, file_limit: int) -> HttpLimits:
    """``wanted``, with no more connections than the file limit leaves room for."""
    room = max(16, file_limit - FILES_RESERVED)
    if wanted.max_connections <= room:
        return wanted
    log.warning(
        "open-file limit %d: at most %d connections instead of %d",
        file_limit,
        room,
        wanted.max_connections,
    )
    return HttpLimits(
        wanted.header_timeout_s,
        wanted.body_timeout_s,
        room,
        min(wanted.max_waiting, max(1, room // 2)),
    )
