"""GL fixtures for the viewer tests: the only place tests create GL contexts.

Contexts come from ``sim.viewer.context`` (EGL offscreen, or a glfw window under a
display). Each GL test gets the shared EGL context with a small framebuffer bound
(transform feedback reads back zeros on Mesa without one) and ``ctx.error`` checked
before and after. Window tests use ``$DISPLAY`` or start their own ``Xvfb``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator

import pytest

from sim.errors import ViewerError


@pytest.fixture(scope="session")
def egl_context():
    """The session's EGL context with its small framebuffer (created once, never freed
    while bound: moderngl rebinds the current framebuffer after creating another)."""
    from sim.viewer.context import create_offscreen

    try:
        ctx = create_offscreen()
    except ViewerError as exc:
        pytest.skip(str(exc))
    fbo = ctx.simple_framebuffer((16, 16))
    yield ctx, fbo
    fbo.release()
    ctx.release()


@pytest.fixture
def ctx(egl_context):
    """The EGL context made current, a 16x16 framebuffer bound, ``GL_NO_ERROR`` before and
    after each test."""
    context, fbo = egl_context
    with context:  # current again, even if the code under test made its own context
        fbo.use()
        assert context.error == "GL_NO_ERROR", "a GL error was left by an earlier test"
        yield context
        assert context.error == "GL_NO_ERROR"


def _die_with_parent() -> None:
    """In the Xvfb child: SIGTERM when pytest dies, even by a segfault (Linux prctl;
    elsewhere only the fixture's teardown stops the server)."""
    import contextlib
    import ctypes
    import signal

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class _Xvfb:
    """A private Xvfb server, restarted if something killed it between tests."""

    def __init__(self, exe: str, log_dir) -> None:
        self.exe, self.log_dir = exe, log_dir
        self.proc: subprocess.Popen | None = None
        self.name: str | None = None
        self.restarts = -1

    def ensure(self) -> str:
        if self.proc is not None and self.proc.poll() is None:
            return self.name
        self.restarts += 1
        # Explicit numbers away from :0.. (other sessions' servers take the low ones with
        # -displayfd); a number in use makes Xvfb exit, then the next one is tried.
        # -noreset: by default the server resets when its last client leaves and refuses
        # connections meanwhile (one test's window closes, the next one's fails to open).
        first = 100 + os.getpid() % 400
        for number in range(first, first + 20):
            if self._start(number):
                self.name = f":{number}"
                os.environ["DISPLAY"] = self.name
                return self.name
        pytest.skip("Xvfb did not start (see its logs under the test tmp dir)")

    def _start(self, number: int) -> bool:
        read_fd, write_fd = os.pipe()
        with open(self.log_dir / f"xvfb-{self.restarts}-{number}.log", "w") as log:
            self.proc = subprocess.Popen(
                [self.exe, f":{number}", "-displayfd", str(write_fd)]
                + ["-screen", "0", "1024x768x24", "-nolisten", "tcp", "-noreset"],
                pass_fds=(write_fd,),
                stdout=log,
                stderr=log,
                preexec_fn=_die_with_parent,
            )
        os.close(write_fd)
        with os.fdopen(read_fd) as fh:
            ready = fh.readline().strip()  # written once the server accepts clients
        if ready == str(number) and self.proc.poll() is None:
            return True
        self.stop()
        return False

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self.proc = None


@pytest.fixture(scope="session")
def _xserver(tmp_path_factory) -> Iterator[_Xvfb | None]:
    if os.environ.get("DISPLAY"):
        yield None
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no DISPLAY and no Xvfb (apt-get install xvfb)")
    server = _Xvfb(xvfb, tmp_path_factory.mktemp("xvfb"))
    try:
        yield server
    finally:
        server.stop()
        os.environ.pop("DISPLAY", None)


@pytest.fixture
def display(_xserver) -> str:
    """An X display: ``$DISPLAY`` if set, else a private ``Xvfb`` (skip if neither)."""
    return os.environ["DISPLAY"] if _xserver is None else _xserver.ensure()


@pytest.fixture(scope="session")
def graph_cache(tmp_path_factory) -> str:
    """A private CROWDFACE_CACHE holding the built-in database's motion graphs."""
    from sim.motion.cache import graphs_for

    path = str(tmp_path_factory.mktemp("crowdface-cache"))
    old = os.environ.get("CROWDFACE_CACHE")
    os.environ["CROWDFACE_CACHE"] = path
    try:
        graphs_for("builtin")
    finally:
        if old is None:
            os.environ.pop("CROWDFACE_CACHE")
        else:
            os.environ["CROWDFACE_CACHE"] = old
    return path
