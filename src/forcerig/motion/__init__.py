"""Posing and animation: forward kinematics and linear blend skinning (§3.4)."""
