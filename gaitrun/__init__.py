"""gaitrun: Hildebrand / geometric-mechanics gaits on Dynamixel robots, and their tracking analysis."""

__version__ = "0.1.0"
