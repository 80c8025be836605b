# Types of the compiled module built from _kernels.c (see there and blending.blend_recursion for the meaning).
import numpy as np

def blend_recursion(world: np.ndarray, local: np.ndarray, desired: np.ndarray, step_angles: np.ndarray,
                    local_limits: np.ndarray | None, parents: np.ndarray, heading_root: int,
                    blended_locals: np.ndarray) -> None: ...
