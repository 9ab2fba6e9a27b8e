"""Widgets of the parts screen."""
