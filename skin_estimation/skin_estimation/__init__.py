"""State estimation, in-situ geometry learning and stiffness learning for skin-driven segments."""
