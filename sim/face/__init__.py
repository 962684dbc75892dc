"""Per-character faces, composed not stored: identity, retargeting, life, composition.

``pose(t) = head(t) o [neutral + retarget(identity, displacement * amplitude) + blink + eyes]``
(DESIGN.md, "A face is composed, not stored"). Pure numpy; never imports esper or GL.
"""
