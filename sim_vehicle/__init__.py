"""The simulated world: the UAV, the ground targets and the camera, on the shared models."""
