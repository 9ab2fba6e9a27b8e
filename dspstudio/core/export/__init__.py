"""Exports of plans and experiments: MCAP, human-worker guide, JSON, charts."""
