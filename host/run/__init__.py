"""The run-folder format: a new folder per run, ticks.csv, its columns and rows, reading a run back."""
