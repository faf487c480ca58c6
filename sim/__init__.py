"""Closed loop: the robot drives among simulated people on its own social map.

See docs/architecture.md.
"""
