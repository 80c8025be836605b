"""The compiled inner loops of the analysis (_kernels.c), or None where they were not built (no C compiler
when the package was installed): pitch.py and intensity.py then run their numpy/Python code, which computes
the same (test_kernels.py compares the two on real speech)."""

from __future__ import annotations

from types import ModuleType

kernels: ModuleType | None
try:
    from prosody_audio import _kernels as kernels
except ImportError:
    kernels = None
