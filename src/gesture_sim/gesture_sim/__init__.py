"""MuJoCo simulation of the project's upper-body humanoid."""
