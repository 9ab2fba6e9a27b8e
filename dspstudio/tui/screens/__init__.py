"""The app's screens, one per step of the operator's job."""
