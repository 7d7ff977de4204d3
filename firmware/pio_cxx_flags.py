"""PlatformIO pre-script: platformio.ini's [legswing] cxx_flags, C++ files only.

build_flags reach C and C++ alike; -fno-rtti and -fno-exceptions on a C file
(the Teensy core's startup.c, Unity's unity.c) are a warning per file.
"""

import shlex

Import("env")  # type: ignore[name-defined]  # noqa: F821  (SCons global)

env.Append(  # type: ignore[name-defined]  # noqa: F821
    CXXFLAGS=shlex.split(env.GetProjectConfig().get("legswing", "cxx_flags"))  # noqa: F821
)
