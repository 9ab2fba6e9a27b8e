"""The label vocabulary: a part's tasks and flags, without numpy (the command line's help names
the tasks before it loads anything heavy)."""

TASKS = ("screw", "bolt", "nut", "plate", "graspable", "manual")
FLAGS = ("value", "base", "ignore", "flexible", "permanent")
THREADED_TASKS = ("screw", "bolt")  # the fastener of a threaded joint: it turns out of its thread
FIXING_TASKS = ("screw", "bolt", "nut")  # every fixing: a threaded fastener or its nut
