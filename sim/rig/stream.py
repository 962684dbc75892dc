"""Live AU / ARKit stream of a running crowd: ZeroMQ PUB or OSC over UDP.

``open_stream(url, neutral)`` gives a ``Publisher``; ``publish(time, tick, names,
poses)`` is called once per tick and never blocks it: the tick hands a copy of the
poses to a bounded queue (``QUEUE_TICKS`` ticks) and a worker thread solves their AUs
(``sim.rig.aus`` against ``neutral``), encodes and sends them. A
tick that finds the queue full is dropped and counted (``dropped``); so is a ZeroMQ
message a slow subscriber's full pipe refuses.

``zmq://HOST:PORT`` binds a PUB socket (``tcp://HOST:PORT``); per character and tick one
multipart message: topic ``crowdface/NAME``, timestamp (sim seconds, ASCII), and a
JSON body ``{"name", "tick", "time", "aus": {"AU01": r, ...}, "blendshapes":
{"eyeBlinkLeft": w, ...}, "head": {"roll", "scale", "x", "y"}}`` (AUs 0-5, blendshapes
0-1). Subscribers filter by topic prefix.

``osc://HOST:PORT`` sends OSC bundles over UDP: per tick ``/crowdface/tick`` (int tick,
float time), then per character ``/crowdface/NAME/aus`` (17 floats, OpenFace's AU_r
order), ``/crowdface/NAME/arkit`` (52 floats, Apple's order) and ``/crowdface/NAME/head``
(roll, scale, x, y); OSC's reserved characters in NAME become ``_``. A tick's messages
are packed into bundles of at most ``OSC_BUNDLE_BYTES`` (UDP datagrams), in order; small
crowds get one bundle per tick.

Both need optional extras: ``pip install crowdface[stream]`` (pyzmq, python-osc).
"""

from __future__ import annotations

import contextlib
import json
import queue
import threading
from dataclasses import dataclass
from urllib.parse import urlsplit

import numpy as np

from sim.errors import InputError
from sim.rig.arkit import ARKIT_52, arkit_weights
from sim.rig.aus import OPENFACE_AU_R, au_name, lip_gap, make_solver, openface_aus, solve_weights

SCHEMES = ("zmq", "osc")
QUEUE_TICKS = 64
OSC_BUNDLE_BYTES = 8192
ZMQ_HWM = 10_000
#: Milliseconds a closing ZeroMQ stream may spend sending what is queued.
CLOSE_LINGER_MS = 500
EXTRA = "stream"


def _missing(module: str) -> InputError:
    return InputError(
        f"{module} is not installed; install the extra: pip install 'crowdface[{EXTRA}]'",
        "--stream",
    )


@dataclass(frozen=True, slots=True)
class Endpoint:
    scheme: str
    host: str
    port: int


def parse_url(url: str) -> Endpoint:
    """``zmq://HOST:PORT`` or ``osc://HOST:PORT`` -> Endpoint; anything else is an error."""
    parts = urlsplit(url)
    if parts.scheme not in SCHEMES:
        raise InputError(
            f"unknown stream scheme {parts.scheme or '(none)'!r} in {url!r} "
            "(expected zmq://HOST:PORT or osc://HOST:PORT)",
            "--stream",
        )
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None or not 0 < port < 65536 or parts.path not in ("", "/"):
        raise InputError(f"expected {parts.scheme}://HOST:PORT, got {url!r}", "--stream")
    return Endpoint(parts.scheme, parts.hostname, port)


class Publisher:
    """Sends ticks from a worker thread; ``publish`` only enqueues (see module doc)."""

    def __init__(self, endpoint: Endpoint, sender, neutral: np.ndarray | None) -> None:
        self.endpoint = endpoint
        #: (68, 2) shared by all, or (N, 68, 2); may be set after opening, before publishing
        self.neutral = None if neutral is None else np.asarray(neutral, dtype=np.float64)
        self.sent = 0  # messages handed to the socket
        self.dropped = 0  # ticks or messages dropped
        self._send = sender
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_TICKS)
        self._thread = threading.Thread(target=self._run, name="crowdface-stream", daemon=True)
        self._thread.start()

    def publish(
        self,
        time: float,
        tick: int,
        names: list[str],
        poses: np.ndarray,
        head: np.ndarray | None = None,
    ) -> None:
        """Queue one tick: ``poses`` (N, 68, 2) aligned to the neutral, ``head`` (N, 4)."""
        if head is None:
            head = np.tile([0.0, 1.0, 0.0, 0.0], (len(names), 1))
        item = (float(time), int(tick), list(names), np.array(poses), np.array(head))
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def _run(self) -> None:
        solver = None
        while True:
            item = self._queue.get()
            if item is None:
                return
            time, tick, names, poses, head = item
            self.neutral = np.asarray(self.neutral, dtype=np.float64)
            if self.neutral.ndim == 2:  # one neutral: the crowd is T = N frames of one face
                solver = solver or make_solver(self.neutral)
                w = solve_weights(poses[None] - self.neutral, solver)[0]
                gap = lip_gap(poses, self.neutral)
            else:
                solver = solver or make_solver(self.neutral)
                w = solve_weights(poses[:, None] - self.neutral[:, None], solver)[:, 0]
                gap = lip_gap(poses[:, None], self.neutral)[:, 0]
            r, _ = openface_aus(w, gap)
            shapes = arkit_weights(w)
            self._send(self, time, tick, names, r, shapes, head)

    def close(self, timeout: float = 2.0) -> None:
        """Send what is queued (up to ``timeout`` s), then stop the worker and the socket."""
        with contextlib.suppress(queue.Full):
            self._queue.put(None, timeout=timeout)
        self._thread.join(timeout)
        closer = getattr(self._send, "close", None)
        if closer is not None:
            closer()

    def __enter__(self) -> Publisher:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def body(
    name: str, tick: int, time: float, r: np.ndarray, shapes: np.ndarray, head: np.ndarray
) -> dict:
    """The JSON body of one character's ZeroMQ message."""
    return {
        "name": name,
        "tick": tick,
        "time": round(time, 6),
        "aus": {au_name(a): round(float(v), 4) for a, v in zip(OPENFACE_AU_R, r, strict=True)},
        "blendshapes": {n: round(float(v), 4) for n, v in zip(ARKIT_52, shapes, strict=True)},
        "head": dict(
            zip(("roll", "scale", "x", "y"), (round(float(v), 5) for v in head), strict=True)
        ),
    }


class _ZmqSender:
    def __init__(self, ep: Endpoint) -> None:
        try:
            import zmq
        except ImportError:
            raise _missing("pyzmq") from None
        self.zmq = zmq
        self.ctx = zmq.Context()
        # XPUB with NODROP: a full subscriber pipe refuses instead of dropping silently,
        # so drops are counted; with no subscriber, messages go nowhere (as with PUB).
        self.sock = self.ctx.socket(zmq.XPUB)
        self.sock.setsockopt(zmq.SNDHWM, ZMQ_HWM)
        self.sock.setsockopt(zmq.XPUB_NODROP, 1)
        self.sock.setsockopt(zmq.LINGER, 0)
        try:
            self.sock.bind(f"tcp://{ep.host}:{ep.port}")
        except zmq.ZMQError as exc:
            self.sock.close()
            self.ctx.term()
            raise InputError(f"cannot bind {ep.host}:{ep.port}: {exc}", "--stream") from None

    def __call__(self, pub: Publisher, time, tick, names, r, shapes, head) -> None:
        stamp = f"{time:.6f}".encode()
        for i, nm in enumerate(names):
            msg = json.dumps(body(nm, tick, time, r[i], shapes[i], head[i]), separators=(",", ":"))
            try:
                self.sock.send_multipart(
                    [f"crowdface/{nm}".encode(), stamp, msg.encode()], flags=self.zmq.NOBLOCK
                )
                pub.sent += 1
            except self.zmq.Again:
                pub.dropped += 1

    def close(self) -> None:
        # LINGER 0 (set at open) discards what the socket has not yet written out, so a
        # close straight after the last tick's send could lose it: flush for a bounded
        # time instead (a gone or stuck subscriber costs at most CLOSE_LINGER_MS)
        self.sock.close(linger=CLOSE_LINGER_MS)
        self.ctx.term()


_OSC_RESERVED = str.maketrans({c: "_" for c in " #*,/?[]{}"})


def osc_name(name: str) -> str:
    """``name`` as one OSC address part (OSC reserves `` #*,/?[]{}``: each becomes ``_``)."""
    return name.translate(_OSC_RESERVED) or "_"


class _OscSender:
    def __init__(self, ep: Endpoint) -> None:
        try:
            from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
            from pythonosc.osc_message_builder import OscMessageBuilder
        except ImportError:
            raise _missing("python-osc") from None
        import socket

        self.Bundle, self.Message, self.now = OscBundleBuilder, OscMessageBuilder, IMMEDIATELY
        try:
            self.sock = socket.getaddrinfo(ep.host, ep.port, type=socket.SOCK_DGRAM)[0]
        except OSError as exc:
            raise InputError(f"cannot resolve {ep.host}: {exc}", "--stream") from None
        family, kind, proto, _, addr = self.sock
        self.addr = addr
        self.udp = socket.socket(family, kind, proto)
        self.udp.setblocking(False)

    def _message(self, address: str, values) -> object:
        m = self.Message(address=address)
        for v in values:
            m.add_arg(v)
        return m.build()

    def __call__(self, pub: Publisher, time, tick, names, r, shapes, head) -> None:
        msgs = [self._message("/crowdface/tick", [int(tick), float(time)])]
        for i, name in enumerate(names):
            nm = osc_name(name)
            msgs.append(self._message(f"/crowdface/{nm}/aus", [float(v) for v in r[i]]))
            msgs.append(self._message(f"/crowdface/{nm}/arkit", [float(v) for v in shapes[i]]))
            msgs.append(self._message(f"/crowdface/{nm}/head", [float(v) for v in head[i]]))
        bundle, size = self.Bundle(self.now), 16
        for m in msgs:
            if size + 4 + m.size > OSC_BUNDLE_BYTES and size > 16:
                self._send(pub, bundle)
                bundle, size = self.Bundle(self.now), 16
            bundle.add_content(m)
            size += 4 + m.size
        self._send(pub, bundle)

    def _send(self, pub: Publisher, bundle) -> None:
        try:
            self.udp.sendto(bundle.build().dgram, self.addr)
            pub.sent += 1
        except (BlockingIOError, OSError):
            pub.dropped += 1

    def close(self) -> None:
        self.udp.close()


def open_stream(url: str, neutral: np.ndarray | None = None) -> Publisher:
    """A publisher for ``url`` (see module doc); errors are one-line ``InputError``s.

    ``neutral`` (68, 2), or (N, 68, 2) one per character: the faces at rest.
    """
    ep = parse_url(url)
    sender = _ZmqSender(ep) if ep.scheme == "zmq" else _OscSender(ep)
    return Publisher(ep, sender, neutral)
