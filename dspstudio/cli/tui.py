"""CLI commands of this stage; registered on dspstudio.cli.app."""
