"""Widgets of the products screen."""
