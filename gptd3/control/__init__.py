"""Hand-written controllers and the planner: PID, Kanayama, the residual composition and GP-MPPI."""
