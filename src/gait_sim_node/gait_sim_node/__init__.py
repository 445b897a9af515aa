"""MuJoCo HOAP-2 model, central pattern generator gait, trial execution and the simulator node."""
