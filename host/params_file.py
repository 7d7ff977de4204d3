"""A parameter file: a JSON object of parameter names to values.

The one reader of the format, for ``legswing replay --params``, ``legswing
sim ... --params`` and ``legswing params load`` alike.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from legswing.sim.reference.params import Params, ParamStatus, params_from_mapping, validate


class ParamsFileError(ValueError):
    """The file cannot be read, is not a JSON object, or names a bad set."""


def read_overrides(path: Path) -> dict[str, Any]:
    """The file's ``{name: value}`` object, not yet checked against the table."""
    try:
        data: Any = json.loads(path.read_text())
    except OSError as exc:
        raise ParamsFileError(f"cannot read {path}: {exc.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ParamsFileError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ParamsFileError(f"{path}: expected a JSON object of parameter names to values")
    return data


def load_params(path: Path | None) -> Params:
    """Defaults (paper Sec. 4.1) overridden by the file, validated as the firmware would."""
    if path is None:
        return Params()
    try:
        params = params_from_mapping(read_overrides(path))
    except ParamsFileError:
        raise
    except ValueError as exc:
        raise ParamsFileError(f"{path}: {exc}") from None
    status = validate(params)
    if status != ParamStatus.OK:
        raise ParamsFileError(f"{path}: parameter set rejected: {status.name}")
    return params
