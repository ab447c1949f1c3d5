"""Sequence I/O: ASL/EuRoC folders in (IMU, camera index, ground truth), TUM trajectories out."""
