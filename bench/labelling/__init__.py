"""Labelling images by simulated trials (bench dataset): candidate sampling, generation, replay, agreement."""
