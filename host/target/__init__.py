"""Builds for the target: platformio.ini flags, the Cortex-M7 cross-build and QEMU, the source checkout."""
