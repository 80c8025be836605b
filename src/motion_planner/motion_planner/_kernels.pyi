# Types of the compiled module built from _kernels.c (see there and blending.blend_recursion for the meaning).
import numpy as np

def blend_recursion(world: np.ndarray, local: np.ndarray, desired: np.ndarray, step_angles: np.ndarray,
                    local_limits: np.ndarray | None, parents: np.ndarray, heading_root: int,
                    blended_locals: np.ndarray) -> None: ...
def joint_angles(local: np.ndarray, columns: np.ndarray, axes_order: np.ndarray, axes_signs: np.ndarray,
                 rules: np.ndarray, twist_axes: np.ndarray, signs: np.ndarray, offsets: np.ndarray,
                 out: np.ndarray) -> None: ...
