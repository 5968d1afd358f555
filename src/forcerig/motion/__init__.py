"""Motion: posing (forward kinematics and linear blend skinning, §3.4), clips (BVH, glTF, FBX,
the shipped library) and retargeting them onto rigs."""
