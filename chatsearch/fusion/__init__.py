"""Recursive Bayesian grid filter: human language and robot detections fused into one posterior."""
