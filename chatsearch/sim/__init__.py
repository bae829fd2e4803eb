"""The simulated search world: scenarios, robot, planner, security cameras, simulated operator."""
