"""calib: rigid transforms, quaternions, camera models, the TF buffer."""
