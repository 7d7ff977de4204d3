"""legswing host tools: logger, commands, analysis and the command line."""
