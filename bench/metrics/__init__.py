"""Offline grasp metrics (rectangle metric, confidence intervals)."""
