"""Curvature control of skin-driven segments: feedforward, PD feedback and both (next phase)."""
