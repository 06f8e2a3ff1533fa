"""Swerve: partition-based pursuit-evasion control (Goode's dissertation, Ch. 5-7)."""

__version__ = "0.1.0"
