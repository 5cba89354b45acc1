"""The processes of a run: world, planner, leader, follower, recorder."""
