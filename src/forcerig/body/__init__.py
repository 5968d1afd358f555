"""The body: orientation, body plan, joint roles, anatomical placement and bone names."""

from .plan import find_body  # noqa: E402,F401  (the body stage of forcerig.rig)
