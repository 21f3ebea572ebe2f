"""Training the neural controller in the simulator without rendering (docs/architecture.md §5)."""
