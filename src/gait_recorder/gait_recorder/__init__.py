"""Run recording: the run recorder node (one rosbag2 bag per optimisation run), bag writing and
reading (rosbags; MCAP and sqlite3), ``bag_info`` and ``replay``."""
