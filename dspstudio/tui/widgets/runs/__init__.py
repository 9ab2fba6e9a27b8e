"""Widgets of the runs screen."""
