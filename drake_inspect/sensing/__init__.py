"""What the camera sees: the target's points and faces, the noise models, the visibility gates, the model."""
