"""Rosbag2 recording, replay and replay evaluation for the gesture pipeline."""
