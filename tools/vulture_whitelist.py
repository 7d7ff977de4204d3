"""Names vulture reports (``vulture``, configured in pyproject.toml) that are used after all.

vulture matches by name; this file is read, never imported or run. Each entry
says who uses it. Real dead code is deleted, never listed here.
"""
# ruff: noqa
# mypy: ignore-errors

signum  # the signal handlers' signature (host/record/logger.py)
__getattr__  # the package's lazy attributes, PEP 562 (legswing/__init__.py)
_.terminal  # solve_ivp reads an event function's ``terminal`` (sim/pendulum.py)
pytest_terminal_summary  # a pytest hook (tests/conftest.py)
pytestmark  # pytest's module mark (tests/test_benches.py)
# The enums' members mirror the core's values (params.hpp), the zero ones included.
GRADIENT
RAW
CLIP
IDENTITY
# A build's record says where it was built and what went into it (host/target/build.py, sih_build.py).
directory
harness_objects
# sim/law_compare.py's LawRow keeps every metric it computes; `sim laws` prints a subset.
mean_abs_pct
angle_offset  # a plant.json parameter (sim/plant_model.py), read and written by name
_library  # an autouse fixture (tests/test_odrive_upstream.py)
# The protocol codec's segments: the generated message tables use them (host/wire/autogen/messages.py).
Text
ScalarList
Nested
