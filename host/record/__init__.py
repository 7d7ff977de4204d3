"""Recording: the live logger, the recorder that turns bytes into a run folder, status, offline decode."""
