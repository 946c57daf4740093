"""Named model parameters with bounds and vary flags (in the spirit of lmfit's ``Parameters``).

Every consumer reads parameters by name (``params["k_t"].value``); the flat decision vector of an
optimiser exists only through :meth:`Parameters.as_vector` / :meth:`Parameters.update_from_vector`,
the one place where index arithmetic lives.

Swing stiffnesses are named per leg and per swing phase:

* ``k_pre_<leg>``: the swing already under way when the first stride starts (it ends in that
  stride's touchdown): the authors' ``k_pre`` of stride 0;
* ``k_swing_<leg>_<n>`` (``n = 0, 1, ...``): the swing that *starts* in stride ``n`` (at that
  leg's liftoff); it is stride ``n``'s ``k_post`` and stride ``n + 1``'s ``k_pre``. This is the
  paper's stride-wise stiffness ``k_swing,i^n`` (counted from 0 here).

The paper's ``Delta k_swing,i`` of a two-stride transition is ``k_swing_<leg>_0 - k_pre_<leg>``
(:func:`delta_k_swing`, the one definition sledmj uses under that name): the swing that starts
in the first stride (and places the second stride's touchdowns) against the swing before it
(which ends in the first stride's touchdowns); from the authors' transition files this
reproduces the published values (e.g. TranR->RotL: LH -23.80, RH +23.11). A different quantity,
``k_swing_<leg>_1 - k_swing_<leg>_0`` (the swing that starts in the second stride against the
one before it; it acts only after the second stride's liftoffs), is :func:`delta_k_swing_next`
(the ``delta_k_swing_next`` of a result file).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Iterable, Iterator, Mapping

import numpy as np

from sledmj.errors import ParameterError
from sledmj.model.legs import LEG_TO_LIMB, LEGS, LIMBS


@dataclass(frozen=True)
class Parameter:
    """One named scalar with bounds, a vary flag and a unit.

    ``scale`` is its typical magnitude: optimisers step in ``value / scale``.
    """

    name: str
    value: float
    min: float = -math.inf
    max: float = math.inf
    vary: bool = False
    scale: float = 1.0
    unit: str = ""
    doc: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", float(self.value))
        object.__setattr__(self, "min", float(self.min))
        object.__setattr__(self, "max", float(self.max))
        if not math.isfinite(self.value):
            raise ParameterError(f"parameter {self.name!r}: value {self.value} is not finite")
        if self.min > self.max:
            raise ParameterError(f"parameter {self.name!r}: min {self.min} > max {self.max}")
        if not (self.min <= self.value <= self.max):
            raise ParameterError(
                f"parameter {self.name!r}: value {self.value:g} outside its bounds [{self.min:g}, {self.max:g}]"
            )
        if not (self.scale > 0 and math.isfinite(self.scale)):
            raise ParameterError(f"parameter {self.name!r}: scale must be positive, got {self.scale}")


class Parameters(Mapping[str, Parameter]):
    """An ordered, immutable collection of :class:`Parameter`; changes return a new collection."""

    def __init__(self, params: Iterable[Parameter]):
        self._p: dict[str, Parameter] = {}
        for p in params:
            if p.name in self._p:
                raise ParameterError(f"parameter {p.name!r} given twice")
            self._p[p.name] = p

    # Mapping protocol -------------------------------------------------------------------
    def __getitem__(self, name: str) -> Parameter:
        try:
            return self._p[name]
        except KeyError:
            raise ParameterError(f"unknown parameter {name!r} (known: {', '.join(self._p)})") from None

    def __contains__(self, name: object) -> bool:
        return name in self._p

    def __iter__(self) -> Iterator[str]:
        return iter(self._p)

    def __len__(self) -> int:
        return len(self._p)

    def __repr__(self) -> str:
        rows = ", ".join(f"{p.name}={p.value:.6g}{'*' if p.vary else ''}" for p in self._p.values())
        return f"Parameters({rows})"

    # Values -----------------------------------------------------------------------------
    def value(self, name: str) -> float:
        return self[name].value

    def valuesdict(self) -> dict[str, float]:
        """``{name: value}`` of every parameter (as lmfit's ``Parameters.valuesdict``)."""
        return {n: p.value for n, p in self._p.items()}

    def set(self, name: str, **changes: Any) -> "Parameters":
        """A copy with one parameter's fields changed (``value``, ``min``, ``max``, ``vary``, ``scale``)."""
        p = self[name]
        bad = set(changes) - {"value", "min", "max", "vary", "scale"}
        if bad:
            raise ParameterError(f"parameter {name!r}: cannot set {', '.join(sorted(bad))}")
        new = dict(self._p)
        new[name] = replace(p, **changes)
        return Parameters(new.values())

    def with_values(self, values: Mapping[str, float]) -> "Parameters":
        """A copy with several values changed (bounds are checked, names must exist)."""
        new = dict(self._p)
        for name, v in values.items():
            new[name] = replace(self[name], value=float(v))
        return Parameters(new.values())

    def with_vary(self, names: Iterable[str], vary: bool = True) -> "Parameters":
        new = dict(self._p)
        for name in names:
            new[name] = replace(self[name], vary=vary)
        return Parameters(new.values())

    def extend(self, params: Iterable[Parameter]) -> "Parameters":
        return Parameters([*self._p.values(), *params])

    # The flat decision vector: the only index arithmetic on parameters --------------------
    def varying(self) -> tuple[str, ...]:
        """Names of the parameters with ``vary=True``, in order: the decision vector's entries."""
        return tuple(n for n, p in self._p.items() if p.vary)

    def as_vector(self, *, scaled: bool = False) -> np.ndarray:
        """Values of the varying parameters (divided by their ``scale`` if ``scaled``)."""
        ps = [self._p[n] for n in self.varying()]
        return np.array([p.value / p.scale if scaled else p.value for p in ps], dtype=float)

    def update_from_vector(self, x: np.ndarray, *, scaled: bool = False, clip: bool = False) -> "Parameters":
        """A copy with the varying parameters set from ``x`` (the inverse of :meth:`as_vector`)."""
        names = self.varying()
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != len(names):
            raise ParameterError(f"decision vector has {x.size} entries but {len(names)} parameters vary")
        new = dict(self._p)
        for n, xi in zip(names, x):
            p = self._p[n]
            v = xi * p.scale if scaled else xi
            if clip:
                v = min(max(v, p.min), p.max)
            new[n] = replace(p, value=float(v))
        return Parameters(new.values())

    def bounds(self, *, scaled: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the varying parameters, as vectors."""
        ps = [self._p[n] for n in self.varying()]
        lo = np.array([p.min / (p.scale if scaled else 1.0) for p in ps])
        hi = np.array([p.max / (p.scale if scaled else 1.0) for p in ps])
        return lo, hi

    # Serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {
            n: {"value": p.value, "min": p.min, "max": p.max, "vary": p.vary, "scale": p.scale, "unit": p.unit}
            for n, p in self._p.items()
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Mapping[str, Any]], *, template: "Parameters | None" = None) -> "Parameters":
        """Inverse of :meth:`to_dict`; fields missing in ``d`` come from ``template`` when given."""
        out = []
        for n, fields in d.items():
            base = template._p.get(n) if template is not None else None
            kw = {k: fields[k] for k in ("value", "min", "max", "vary", "scale", "unit") if k in fields}
            for k in ("min", "max"):
                if k in kw and kw[k] is None:
                    kw[k] = -math.inf if k == "min" else math.inf
            out.append(replace(base, **kw) if base is not None else Parameter(name=n, **kw))
        return cls(out)


# --------------------------------------------------------------------------------------------
# The model's parameter set (docs/model.md section 4, Table I)
# --------------------------------------------------------------------------------------------

#: name -> (Table-I start value, min, max, unit, meaning)
_BODY_TABLE: dict[str, tuple[float, float, float, str, str]] = {
    "k": (10.0, 1.0, 60.0, "m g / l0", "mean leg stiffness; k_H = 2k/(1 + 1/k_r), k_F = 2k/(1 + k_r)"),
    "k_r": (1.0, 0.2, 5.0, "1", "hind/fore leg stiffness ratio"),
    "J": (1.1, 0.1, 60.0, "m l0^2", "torso pitch inertia"),
    "l": (1.0, 0.5, 1.6, "l0", "rest leg length"),
    "l_b": (0.5, 0.1, 0.9, "torso length", "CoM to hip distance; CoM to shoulder is 1 - l_b"),
    "M_L": (0.1, 0.005, 5.0, "m", "load mass"),
    "k_t": (10.0, 0.1, 60.0, "m g / l0", "tugline stiffness"),
    "l_t": (2.0, 0.5, 6.0, "l0", "tugline rest length"),
    "mu": (0.1, 0.0, 1.0, "1", "load friction coefficient"),
    "theta_s": (0.1, -0.5, 0.5, "rad", "slope angle (gravity tilted by it)"),
    "H_L": (0.7, -0.5, 2.0, "l0", "height of the tugline's load end"),
}
K_SWING_DEFAULT = 20.0
K_SWING_BOUNDS = (0.5, 150.0)
_FIXED_BY_DEFAULT = {"l_b"}

BODY_PARAMETERS: tuple[str, ...] = tuple(_BODY_TABLE)


def k_pre_name(leg: str) -> str:
    """Name of the stiffness of ``leg``'s swing under way at the start of stride 0."""
    return f"k_pre_{leg}"


def k_swing_name(leg: str, n: int) -> str:
    """Name of the stiffness of ``leg``'s swing that starts in stride ``n`` (0-based)."""
    return f"k_swing_{leg}_{n}"


def _swing_parameter(name: str, value: float, doc: str) -> Parameter:
    lo, hi = K_SWING_BOUNDS
    return Parameter(name, value, lo, hi, vary=True, scale=10.0, unit="m g l0", doc=doc)


def default_parameters(n_strides: int = 1, **values: float) -> Parameters:
    """Table-I parameters for ``n_strides`` strides (all vary except ``l_b``), with overrides.

    >>> p = default_parameters(2, k=8.0)
    >>> p["k"].value, p[k_swing_name("BL", 1)].value
    (8.0, 20.0)
    """
    if n_strides < 1:
        raise ParameterError(f"n_strides must be >= 1, got {n_strides}")
    ps = [
        Parameter(n, v, lo, hi, vary=n not in _FIXED_BY_DEFAULT, scale=max(abs(v), 0.1), unit=u, doc=d)
        for n, (v, lo, hi, u, d) in _BODY_TABLE.items()
    ]
    for leg in LEGS:
        ps.append(_swing_parameter(k_pre_name(leg), K_SWING_DEFAULT, f"swing stiffness of {leg}, swing ending in stride 0"))
    for n in range(n_strides):
        for leg in LEGS:
            ps.append(_swing_parameter(k_swing_name(leg, n), K_SWING_DEFAULT, f"swing stiffness of {leg}, swing starting in stride {n}"))
    return Parameters(ps).with_values(values)


def n_strides_of(params: Parameters) -> int:
    """How many strides' swing stiffnesses ``params`` holds."""
    n = 0
    while all(k_swing_name(leg, n) in params for leg in LEGS):
        n += 1
    return n


def swing_stiffness_table(values: Mapping[str, float], n_strides: int, *, extend: bool = False) -> np.ndarray:
    """(n_strides x 2 x 4): per stride ``[k_pre, k_post]`` per leg (model order), from ``{name: value}``.

    With ``extend``, strides beyond those the parameters hold keep the last stride's ``k_post``
    (a steady gait continued); otherwise they are an error.
    """
    out = np.empty((n_strides, 2, 4))
    for n in range(n_strides):
        for j, leg in enumerate(LEGS):
            pre = k_pre_name(leg) if n == 0 else k_swing_name(leg, n - 1)
            post = k_swing_name(leg, n)
            if post not in values:
                if not extend or n == 0:
                    raise ParameterError(f"no swing stiffness {post!r}: the parameters hold fewer than {n_strides} strides")
                out[n, 0, j] = out[n - 1, 1, j]
                out[n, 1, j] = out[n - 1, 1, j]
                continue
            out[n, 0, j] = values[pre]
            out[n, 1, j] = values[post]
    return out


def delta_k_swing(values: Mapping[str, float]) -> dict[str, float]:
    """The paper's ``Delta k_swing`` per limb (``LH, LF, RF, RH``): ``k_swing_<leg>_0 - k_pre_<leg>``.

    ``values`` is ``{name: value}`` holding both stiffnesses of every leg (module docstring).
    """
    out = {LEG_TO_LIMB[leg]: float(values[k_swing_name(leg, 0)] - values[k_pre_name(leg)]) for leg in LEGS}
    return {limb: out[limb] for limb in LIMBS}


def delta_k_swing_next(values: Mapping[str, float]) -> dict[str, float]:
    """``k_swing_<leg>_1 - k_swing_<leg>_0`` per limb (``LH, LF, RF, RH``): the change of swing
    stiffness one stride later than :func:`delta_k_swing` (it acts only after the second stride's
    liftoffs; not the paper's Delta k_swing)."""
    out = {LEG_TO_LIMB[leg]: float(values[k_swing_name(leg, 1)] - values[k_swing_name(leg, 0)]) for leg in LEGS}
    return {limb: out[limb] for limb in LIMBS}
