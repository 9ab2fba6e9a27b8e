"""The stages of dspstudio on a product store, below the CLI and the TUI and above core/.

Each stage reads what earlier ones stored through one home and never imports a later one:

- readers: the stored relations (with the operator's overrides) and joints;
- plan_input: the plan input and its context, lock explanations, a sequence's summary;
- product, report, revision, tools: import, labels, the CAD report, revisions, tool choice;
- joints, captive, analysis: the relation matrices and what the analysis infers from them;
- robot, verify: the robot simulation and the check of trajectories;
- exact, suggest, selective, planning: exact optima, unlocking edits, partial and full plans;
- export, overrides, manage: the plan's files, matrix overrides, products on disk.

tests/tui/test_import_hygiene.py checks that no import, also inside a function, closes a circle.
"""
