"""Grasp policies shipped with graspbench (registered in bench.policy.POLICIES)."""
