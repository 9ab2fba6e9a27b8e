"""The operator's terminal UI (Textual): products, parts and labels, runs, review."""
