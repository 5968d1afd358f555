"""Motion: clips (BVH, glTF, FBX, the shipped library) and retargeting them onto rigs."""

from .clip import Clip, read_clip

__all__ = ["Clip", "read_clip"]
