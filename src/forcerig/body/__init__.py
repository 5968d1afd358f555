"""The body: orientation, body plan, joint roles, anatomical placement and bone names."""
