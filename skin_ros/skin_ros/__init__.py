"""The shared rclpy layer of the skin stack: every node is built on it; nodes share no other."""
