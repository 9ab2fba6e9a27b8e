"""Robot simulation: workcell, tools, contacts, IK, planning and motion feasibility."""
