"""Dynamixel bus on dynamixel-sdk, servo model tables, the virtual bus and the gait scheduler."""
