"""The hover simulator: trajectories, the rendered downward camera, IMU noise, ASL sequences out."""
