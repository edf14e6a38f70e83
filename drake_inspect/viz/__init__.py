"""Viewers, on top of everything else: figures, the Meshcat animation and the live scene (nothing outside viz/
imports viz/)."""
