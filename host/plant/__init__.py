"""A fitted plant put to work: the controller tuned for it, and a trial compared against it (both run its twin)."""
