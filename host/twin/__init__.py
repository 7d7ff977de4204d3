"""The twin: the firmware's own loop swinging a simulated pendulum, logged through a pty."""
