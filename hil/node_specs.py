"""The node catalog: one frozen spec per node (placeholder, issue 27)."""
