"""The crowd viewer: one instanced moderngl draw for the whole crowd.

Everything GL lives in this package (``sim/`` elsewhere never imports moderngl or
glfw). ``context`` is the one place contexts are created: an EGL standalone context
for offscreen PNG/MP4 rendering and a glfw window for ``crowdface view``.
"""
