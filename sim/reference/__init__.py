"""The Python reference implementation of the firmware's control core.

Mirrors ``firmware/lib/legswing_core/src/legswing/`` module for module and
expression for expression, so that it agrees with the compiled C++ in every
IEEE-754 bit. Python floats are binary64, the type the core uses throughout;
integer fields are masked to their C++ width where C++ would wrap.
"""
