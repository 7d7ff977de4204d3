"""The device: the serial port, the relay socket through a running logger, commands, the parameter plan."""
