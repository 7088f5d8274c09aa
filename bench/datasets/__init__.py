"""Readers for public planar-grasp data sets (Jacquard, Cornell) into GraspSample."""
