"""dspstudio: plan how a product is taken apart by a robot and a human together."""

__version__ = "0.1.0"
