"""Measurement scripts (python -m bench.measure.X): performance, planning latency, sensitivity, IK."""
