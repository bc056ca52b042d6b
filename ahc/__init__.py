"""ahc — the Agile Hauler Curriculum toolkit for Unitree Go2 payload locomotion."""

__version__ = "0.1.0"
