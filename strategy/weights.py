"""Reward weights: the learned ``w`` of the reward ``w^T f(s, a)``, as a JSON file.

File format (UTF-8 JSON, nothing in it is ever executed or unpickled)::

    {
      "weights": {"cell_short_backhand": 0.12, ..., "terminal": 0.9},
      "metadata": {"method": "re", "data": "demos/strokes.csv", "date": "2026-12-14", ...}
    }

``weights`` must name every feature of :data:`strategy.features.FEATURE_NAMES`
exactly once with a number of magnitude at most :data:`WEIGHT_BOUND` (the
features lie in [-1, 1], so a larger weight says nothing a smaller one could
not); ``metadata`` is a flat object of strings, numbers or booleans
(``method``, ``data`` and ``date`` are written by ``robot-tt learn``). The file
is a regular file of at most :data:`WEIGHTS_FILE_CAP_BYTES` (1 MiB), UTF-8 with
or without a byte-order mark.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt.core.files import MIB, FileError, atomic_output, excerpt, read_capped
from strategy import StrategyError
from strategy.features import FEATURE_NAMES, N_FEATURES

WEIGHT_BOUND = 1e6
"""The largest magnitude a weight may have."""

WEIGHTS_FILE_CAP_BYTES = MIB
"""The largest weight file read (a shipped one holds under 2 kB)."""


class WeightsError(StrategyError):
    """A weight file is missing or malformed."""


@dataclass(frozen=True, eq=False)
class RewardWeights:
    """One weight per reward feature, plus where they came from.

    Attributes:
        vector: The weights in the order of ``FEATURE_NAMES``, shape (20,).
        metadata: Method, data, date and any other plain values.
    """

    vector: NDArray[np.float64]
    metadata: MappingProxyType[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        v = np.array(self.vector, dtype=float).reshape(-1)
        if v.shape != (N_FEATURES,):
            raise WeightsError(f"expected {N_FEATURES} weights, got {v.shape[0]}")
        if not np.all(np.isfinite(v)):
            raise WeightsError("weights must be finite numbers")
        if np.any(np.abs(v) > WEIGHT_BOUND):
            raise WeightsError(f"weights must lie within +-{WEIGHT_BOUND:g}")
        v.setflags(write=False)
        object.__setattr__(self, "vector", v)
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    def __reduce__(self) -> tuple[type[RewardWeights], tuple[NDArray[np.float64], dict[str, Any]]]:
        """Sent to another process (a worker's task) as its vector and its plain metadata."""
        return (RewardWeights, (np.array(self.vector), dict(self.metadata)))

    @classmethod
    def from_mapping(cls, weights: dict[str, float], **metadata: Any) -> RewardWeights:
        """Weights from a ``{feature name: value}`` mapping naming every feature."""
        _check_names(set(weights), "weights")
        return cls(
            np.array([weights[n] for n in FEATURE_NAMES], dtype=float), MappingProxyType(metadata)
        )

    def as_dict(self) -> dict[str, float]:
        """``{feature name: weight}`` in feature order."""
        return {n: float(w) for n, w in zip(FEATURE_NAMES, self.vector, strict=True)}

    def reward(self, feature_rows: ArrayLike) -> NDArray[np.float64]:
        """``w^T f`` for feature rows of shape (N, 20)."""
        return np.asarray(feature_rows, dtype=float) @ self.vector

    def normalised(self) -> RewardWeights:
        """The same direction with unit L2 norm (rewards then compare across methods)."""
        norm = float(np.linalg.norm(self.vector))
        if norm == 0.0:
            return self
        return RewardWeights(self.vector / norm, self.metadata)

    def save(self, path: Path | str) -> Path:
        """Write the weight file (atomically: a failed write leaves the file as it was);
        returns its path."""
        out = Path(path)
        doc = {"weights": self.as_dict(), "metadata": dict(self.metadata)}
        try:
            with atomic_output(out, "w", encoding="utf-8") as handle:
                handle.write(json.dumps(doc, indent=2) + "\n")
        except FileError as exc:
            raise WeightsError(str(exc)) from None
        return out


def _check_names(names: set[str], where: str) -> None:
    unknown = sorted(names - set(FEATURE_NAMES))
    missing = [n for n in FEATURE_NAMES if n not in names]
    if unknown:
        raise WeightsError(f"{where}: unknown feature {unknown[0]!r} (known: see FEATURE_NAMES)")
    if missing:
        raise WeightsError(f"{where}: missing feature {missing[0]!r}")


def _reject_constant(token: str) -> float:
    raise ValueError(f"{token} is not a finite number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{excerpt(text)} is not a finite number")
    return value


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 300:
        raise ValueError("an integer with more than 300 digits is not a weight")
    return int(text)


def _unique_object(pairs: list[tuple[str, object]]) -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {key!r} appears twice")
        out[key] = value
    return out


def load_weights(path: Path | str) -> RewardWeights:
    """Read and validate a weight file; every problem is one line naming the file."""
    file = Path(path)
    try:
        text = read_capped(file, WEIGHTS_FILE_CAP_BYTES).decode("utf-8-sig")
    except FileError as exc:
        raise WeightsError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise WeightsError(f"{file}: not UTF-8 text") from exc
    try:
        doc = json.loads(
            text,
            parse_constant=_reject_constant,
            parse_float=_finite_float,
            parse_int=_bounded_int,
            object_pairs_hook=_unique_object,
        )
    except json.JSONDecodeError as exc:
        raise WeightsError(f"{file}: not valid JSON (line {exc.lineno}: {exc.msg})") from exc
    except ValueError as exc:
        raise WeightsError(f"{file}: {exc}") from exc
    except RecursionError:
        raise WeightsError(f"{file}: nested too deeply to be a weight file") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("weights"), dict):
        raise WeightsError(f'{file}: expected an object with a "weights" object')
    extra = sorted(set(doc) - {"weights", "metadata"})
    if extra:
        raise WeightsError(f"{file}: unexpected top-level key {extra[0]!r}")
    weights = doc["weights"]
    _check_names(set(weights), str(file))
    values = []
    for name in FEATURE_NAMES:
        value = weights[name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise WeightsError(
                f"{file}: weight of {name!r} must be a number, got {type(value).__name__}"
            )
        if not math.isfinite(float(value)):
            raise WeightsError(f"{file}: weight of {name!r} is not finite")
        if abs(float(value)) > WEIGHT_BOUND:
            raise WeightsError(
                f"{file}: weight of {name!r} is {float(value):.3g}, beyond +-{WEIGHT_BOUND:g}"
            )
        values.append(float(value))
    metadata = doc.get("metadata", {})
    if not isinstance(metadata, dict):
        raise WeightsError(f'{file}: "metadata" must be an object')
    for key, value in metadata.items():
        if not isinstance(value, str | int | float | bool) or value is None:
            raise WeightsError(f"{file}: metadata {key!r} must be a string, number or boolean")
    return RewardWeights(np.array(values), MappingProxyType(metadata))


SHIPPED = ("mms", "mmg", "re", "centre", "random")
"""Weight files that ship with the project (``strategy/data/weights``; see its README):
the three IRL methods' on the shipped simulated experiment and two baselines."""

DEFAULT = "mms"
"""The shipped weights a match plays with unless told otherwise."""


def shipped_path(name: str) -> Path:
    """The file of the shipped weights ``name`` (one of :data:`SHIPPED`)."""
    if name not in SHIPPED:
        raise WeightsError(f"no shipped weights {name!r} (shipped: {', '.join(SHIPPED)})")
    return Path(str(resources.files("strategy") / "data" / "weights" / f"{name}.json"))


def resolve_weights(name_or_path: str) -> tuple[RewardWeights, str]:
    """Shipped weights by name (``mms``) or a weight file by path; and a label for
    records (the name, or the path as given)."""
    if name_or_path in SHIPPED:
        return load_weights(shipped_path(name_or_path)), name_or_path
    path = Path(name_or_path)
    if not path.exists() and path.suffix != ".json":
        raise WeightsError(
            f"{name_or_path}: no such weight file, and not a shipped name ({', '.join(SHIPPED)})"
        )
    return load_weights(path), name_or_path
