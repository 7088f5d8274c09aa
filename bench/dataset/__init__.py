"""Jacquard-style datasets labelled by simulated trials."""
