"""The conversation: the search session that parses what the operator types, fuses it with the
robot's detections, logs and resumes it. The product's core; ``chatsearch.sim`` is the simulated
world it runs in."""
