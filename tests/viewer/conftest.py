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


@pytest.fixture(scope="session")
def display() -> Iterator[str]:
    """An X display: ``$DISPLAY`` if set, else a private ``Xvfb`` (skip if none)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no DISPLAY and no Xvfb (apt-get install xvfb)")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen(
        [xvfb, "-displayfd", str(write_fd), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        pass_fds=(write_fd,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_fd)
    with os.fdopen(read_fd) as fh:
        number = fh.readline().strip()  # Xvfb writes its display number once it is ready
    if not number:
        proc.kill()
        proc.wait()
        pytest.skip("Xvfb did not start")
    name = f":{number}"
    os.environ["DISPLAY"] = name
    try:
        yield name
    finally:
        os.environ.pop("DISPLAY", None)
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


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
