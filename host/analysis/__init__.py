"""What is done with a recorded run: verify it bit for bit, plot it, replay a stream through the core."""
