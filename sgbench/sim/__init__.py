"""Simulation: task specs, the robot, the ManiSkill3 task and its Gymnasium face."""
