"""Render the character to docs/images/character.png (640x480, a conversational pose).

Run: source scripts/env.sh && python scripts/render_character.py [output.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

from gesture_motion.character import load_rest_pose
from gesture_sim.renderer import Renderer
from gesture_sim.simulation import Simulation

# rad, on top of the rest pose: right hand raised in a beat gesture, left forearm forward, head turned
POSE = {
    "left_shoulder_x": -1.15, "left_shoulder_z": -0.55, "left_elbow": 1.35, "left_wrist_x": 0.25,
    "right_shoulder_x": 0.85, "right_shoulder_z": 0.45, "right_elbow": 1.0, "right_wrist_x": -0.3,
    "neck_z": 0.18, "neck_y": 0.08, "abdomen_z": -0.08,
}


def main() -> None:
    default = Path(__file__).resolve().parents[1] / "docs/images/character.png"
    output = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    humanoid = Simulation().humanoid
    humanoid.reset(humanoid.pose_vector({**load_rest_pose(), **POSE}))
    with Renderer(humanoid.model, 640, 480) as renderer:  # the simulator's default camera
        print(f"wrote {renderer.snapshot(humanoid.data, output)}")


if __name__ == "__main__":
    main()
