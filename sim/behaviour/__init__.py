"""A character's brain (paper sec. 6): mind maps, mood update and decay, action choice.

- ``mindmap``: the typed ``MindMap`` (emotions, stimuli, performing actions, params).
- ``mood``: eq. 2-4, vectorised over (N, E) arrays.
- ``decay``: mood back to personality along linear, quadratic or sigmoid curves.
- ``choose``: the performing action for a mood; representative hints; chains.
- ``knowledge``: resolving a stimulus the receiver may not know (copy, world weights).
- ``mindmap_yaml``: mind maps from YAML (inline or included files) with file:line:col.
- ``render``: text tree, Graphviz DOT and JSON views for ``crowdface mindmap show``.
"""
