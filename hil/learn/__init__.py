"""Training the neural controller in the simulator without rendering (DESIGN §5)."""
