"""MuJoCo simulation of the project's upper-body humanoid.

Modules (ROS-free unless noted):
- ``follower``: ``TrajectoryFollower``, joint_trajectory_controller semantics and input validation.
- ``model``: the URDF in ``mujoco.MjSpec`` with PD servos; ``HumanoidModel`` (lookup by joint name).
- ``simulation``: ``Simulation``, the 100 Hz servo loop joining follower and model.
- ``renderer``: offscreen ``Renderer`` (PNG snapshots) and ``VideoWriter`` (MP4 with audio).
- ``simulator_node`` (ROS 2): the ``simulator`` node wiring topics, parameters and services to them.
"""
