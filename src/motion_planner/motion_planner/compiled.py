"""The compiled inner loops of the planner (_kernels.c: the 7.4 blend recursion, the joint map's angles), or None
where they were not built (no C compiler when the package was installed): blending.py and joint_map.py then run
their numpy code, the reference, which computes the same floats to a few ulps (test_kernels.py compares them)."""

from __future__ import annotations

from types import ModuleType

kernels: ModuleType | None
try:
    from motion_planner import _kernels as kernels
except ImportError:
    kernels = None
