"""legswing host tools, in rooms that import downward only.

    cli/       one module per command group (parsing and printing only)
    twin/      the firmware's own loop swinging a simulated pendulum, logged through a pty
    analysis/  verify, plot, replay: what is done with a recorded run
    record/    the logger and the recorder: a byte stream -> a run folder; decode
    device/    the serial port, the relay socket, commands, the parameter plan
    run/       the run-folder format: folder, ticks.csv, rows, columns, reading back
    target/    the Cortex-M7 and Teensy builds, platformio.ini, the source checkout
    wire/      the wire protocol: framing and codec; autogen/ is generated from the schema
    errors     the one exception the command line prints as a line
"""
