"""Live AU stream: ZeroMQ and OSC subscribers on 127.0.0.1, never blocking the tick."""

from __future__ import annotations

import json
import socket
import time

import numpy as np
import pytest

from sim.errors import InputError
from sim.rig import aus, stream, truth

zmq = pytest.importorskip("zmq")
pytest.importorskip("pythonosc")


def _free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def clip():
    s = truth.au_sequences(1, seed=3, blinks=0.0)[0]
    aligned, neutral, _ = aus.align_to_neutral(s.frames)
    return aligned, neutral


def test_zmq_subscriber_gets_every_tick_in_order(clip):
    aligned, neutral = clip
    port = _free_port()
    pub = stream.open_stream(f"zmq://127.0.0.1:{port}", neutral)
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.connect(f"tcp://127.0.0.1:{port}")
    sub.setsockopt(zmq.SUBSCRIBE, b"crowdface/")
    time.sleep(0.3)  # the slow-joiner: let the subscription reach the publisher
    for t, frame in enumerate(aligned):
        pub.publish(t / 30, t, ["ann", "bo"], np.stack([frame, neutral]))
    pub.close()
    got = []
    while sub.poll(1000):
        got.append(sub.recv_multipart())
    sub.close()
    ctx.term()
    assert len(got) == 2 * len(aligned) and pub.dropped == 0
    bodies = [json.loads(m[2]) for m in got]
    assert [b["tick"] for b in bodies] == [t for t in range(len(aligned)) for _ in range(2)]
    assert [m[0] for m in got[:2]] == [b"crowdface/ann", b"crowdface/bo"]
    assert float(got[-1][1]) == pytest.approx((len(aligned) - 1) / 30)
    last = bodies[-2]
    assert set(last) == {"name", "tick", "time", "aus", "blendshapes", "head"}
    assert len(last["aus"]) == 17 and len(last["blendshapes"]) == 52
    r, _ = aus.openface_aus(
        aus.solve_aus(aligned[-1:], neutral), aus.lip_gap(aligned[-1:], neutral)
    )
    assert last["aus"]["AU12"] == pytest.approx(r[0, aus.OPENFACE_AU_R.index(12)], abs=1e-3)
    assert max(bodies[-1]["aus"].values()) == 0.0  # the neutral face


def test_osc_bundles_arrive_in_order_and_parse(clip):
    from pythonosc.osc_bundle import OscBundle

    aligned, neutral = clip
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    port = rx.getsockname()[1]
    with stream.open_stream(f"osc://127.0.0.1:{port}", neutral) as pub:
        for t in range(10):
            pub.publish(t / 30, t, ["ann"], aligned[t : t + 1])
    ticks = []
    for _ in range(10):
        bundle = OscBundle(rx.recv(65536))
        msgs = list(bundle)
        assert [m.address for m in msgs] == [
            "/crowdface/tick",
            "/crowdface/ann/aus",
            "/crowdface/ann/arkit",
            "/crowdface/ann/head",
        ]
        ticks.append(msgs[0].params[0])
        assert len(msgs[1].params) == 17 and len(msgs[2].params) == 52
    rx.close()
    assert ticks == list(range(10))


def test_a_slow_or_absent_subscriber_never_blocks_the_tick(clip, monkeypatch):
    aligned, neutral = clip
    monkeypatch.setattr(stream, "QUEUE_TICKS", 4)
    pub = stream.open_stream(f"zmq://127.0.0.1:{_free_port()}", neutral)
    orig = pub._send

    def slow(*a):  # a sender stuck on the network
        time.sleep(0.05)
        orig(*a)

    pub._send = slow
    poses = np.repeat(aligned[None, -1], 500, axis=0)  # 500 characters
    start = time.perf_counter()
    for t in range(200):
        pub.publish(t / 30, t, [f"c{i}" for i in range(500)], poses)
    assert time.perf_counter() - start < 2.0  # 200 ticks queued or dropped, not sent
    assert pub.dropped > 150
    pub.close(timeout=1.0)


def test_bad_urls_and_ports_are_one_line_errors(clip):
    _, neutral = clip
    for url in ("http://127.0.0.1:80", "zmq://127.0.0.1", "osc://:9000", "zmq://h:99999", "x"):
        with pytest.raises(InputError, match="--stream"):
            stream.open_stream(url, neutral)
    port = _free_port()
    first = stream.open_stream(f"zmq://127.0.0.1:{port}", neutral)
    try:
        with pytest.raises(InputError, match="cannot bind .*in use"):
            stream.open_stream(f"zmq://127.0.0.1:{port}", neutral)
    finally:
        first.close()


def test_a_missing_extra_names_it(clip, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_zmq(name, *a, **k):
        if name == "zmq" or name.startswith("pythonosc"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_zmq)
    with pytest.raises(InputError, match=r"pyzmq is not installed.*crowdface\[stream\]"):
        stream.open_stream("zmq://127.0.0.1:5999", clip[1])
    with pytest.raises(InputError, match=r"python-osc is not installed.*crowdface\[stream\]"):
        stream.open_stream("osc://127.0.0.1:5999", clip[1])


def test_osc_addresses_escape_reserved_characters():
    assert stream.osc_name("ann") == "ann"
    assert stream.osc_name("a b/c#d") == "a_b_c_d"
    assert stream.osc_name("") == "_"
