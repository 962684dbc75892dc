"""Faces that rigs can use: FACS action units from landmarks, ARKit-52 weights, exports.

``aus`` (the solver, over the generator's AU basis in ``basis``), ``arkit`` (the table),
``take`` (one character's landmarks + AUs), the writers ``openface_csv``, ``livelink``,
``gltf`` and ``exports`` (by kind), and the live ``stream``. Pure numpy over arrays of
landmarks; nothing here touches the World except ``live``.
"""
