"""Collection for the whole tree: 0.2's alias modules are not collected for doctests.

Importing one (as ``--doctest-modules`` would) makes ``torchreal.realize`` and
``torchreal.refine`` the old modules instead of the verbs for the rest of the session;
tests/test_api.py imports them on purpose, where that is the point.
"""

from torchreal._deprecated import MODULES

collect_ignore = [name.replace(".", "/") + ".py" for name in MODULES]
