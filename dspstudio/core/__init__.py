"""Headless core of dspstudio: geometry, labels, relations, robot, search, export."""
