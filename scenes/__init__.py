"""The shipped scenes (YAML, package data installed as ``sim.scenes``; no code here).

Read them through ``sim.scene.shipped.shipped_scene``.
"""
