"""legswing simulator: the paper's pendulum, its linearisation and the Python reference core."""
