"""The label vocabulary: a part's tasks and flags, without numpy (the command line's help names
the tasks before it loads anything heavy)."""

TASKS = ("screw", "bolt", "nut", "plate", "graspable", "manual")
FLAGS = ("value", "base", "ignore", "flexible", "permanent")
