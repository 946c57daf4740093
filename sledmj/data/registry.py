"""What sledmj knows about a recording before reading it: rate, body size and limb mapping.

The two published recordings are recognised by file name. Any other file takes its metadata
from keyword options (the command line's ``--rate-hz --mass-kg --l0-m --limbs``) or from a
TOML sidecar next to it: ``run3.toml`` (or ``run3.csv.toml``) beside ``run3.csv``::

    name = "Dog 3, run 2"     # optional, defaults to the file stem
    rate_hz = 100.0           # nominal sample rate, Hz
    mass_kg = 28.0            # body mass m, kg
    l0_m = 0.52               # leg length l0, m
    force_zero_percentile = 5 # optional, see RecordingMetadata

    [limbs]                   # optional: anatomical limb = CSV column (default: same names)
    LH = "LH"
    LF = "LF"
    RF = "RF"
    RH = "RH"

    [imu]                     # optional: harness frame and label clock (sledmj.imu.frame;
    lateral_axis = "x"        #   written by `python -m sledmj.imu align RECORDING --write`)
    mirrored = false
    label_offset_ms = 28.5

Explicit keyword options override the sidecar, which overrides the registry.
"""

from __future__ import annotations

import argparse
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Literal, TypeAlias

from sledmj.errors import RecordingError
from sledmj.model.legs import LIMBS  # noqa: F401  (anatomical limb order; re-exported for the data side)

G = 9.81
"""Gravity, m/s^2 (the value the authors normalised with)."""

DEFAULT_FORCE_ZERO_PERCENTILE = 5.0
"""Percentile of the whole ``force`` column taken as the slack-line level (see recording.py)."""

LimbChoice: TypeAlias = Literal["published", "header"] | Mapping[str, str]

HEADER_MAPPING: Mapping[str, str] = MappingProxyType({limb: limb for limb in LIMBS})
"""Read each limb from the column of the same name."""

MIRRORED_MAPPING: Mapping[str, str] = MappingProxyType({"LH": "RH", "LF": "RF", "RF": "LF", "RH": "LH"})
"""Left and right swapped relative to the header (Individual 2's published, positional reading)."""


@dataclass(frozen=True)
class RecordingMetadata:
    """Per-recording constants needed to read and normalise a recording.

    Attributes:
        name: human-readable name (e.g. ``"Individual 1"``).
        key: short identifier used in file names (e.g. ``"individual_1"``).
        rate_hz: nominal sample rate, Hz; durations are sample counts divided by it.
        mass_kg: body mass m, kg (force unit m g).
        l0_m: leg length l0, m (time unit sqrt(l0 / g)).
        limb_mapping: anatomical limb (``LH, LF, RF, RH``) -> CSV column holding its stance.
        force_zero_percentile: percentile (0-100) of the whole force column used as slack level.
        g: gravity, m/s^2.
    """

    name: str
    key: str
    rate_hz: float
    mass_kg: float
    l0_m: float
    limb_mapping: Mapping[str, str] = field(default_factory=lambda: dict(HEADER_MAPPING))
    force_zero_percentile: float = DEFAULT_FORCE_ZERO_PERCENTILE
    g: float = G

    def __post_init__(self) -> None:
        for attr in ("rate_hz", "mass_kg", "l0_m", "g"):
            value = getattr(self, attr)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise RecordingError(f"recording metadata {self.name!r}: {attr} must be a positive number, got {value!r}")
        if not 0.0 <= self.force_zero_percentile <= 100.0:
            raise RecordingError(
                f"recording metadata {self.name!r}: force_zero_percentile must be in [0, 100], "
                f"got {self.force_zero_percentile!r}"
            )
        mapping = dict(self.limb_mapping)
        if sorted(mapping) != sorted(LIMBS):
            raise RecordingError(
                f"recording metadata {self.name!r}: limb mapping must name exactly {', '.join(LIMBS)}, got {sorted(mapping)}"
            )
        if len(set(mapping.values())) != 4:
            raise RecordingError(f"recording metadata {self.name!r}: limb mapping uses a column twice: {mapping}")
        object.__setattr__(self, "limb_mapping", MappingProxyType({limb: mapping[limb] for limb in LIMBS}))

    @property
    def time_unit_s(self) -> float:
        """Model time unit sqrt(l0 / g), s."""
        return math.sqrt(self.l0_m / self.g)

    @property
    def force_unit_n(self) -> float:
        """Model force unit m g, N."""
        return self.mass_kg * self.g

    @property
    def mirrored(self) -> bool:
        """True when the limb mapping swaps left and right relative to the header."""
        return dict(self.limb_mapping) == dict(MIRRORED_MAPPING)


@dataclass(frozen=True)
class PublishedRecording:
    """One of the authors' published CSV files: its name, checksum and metadata."""

    filename: str
    sha256: str
    metadata: RecordingMetadata
    header_limbs: tuple[str, ...]  # stance columns in the order the file's header writes them


PUBLISHED: tuple[PublishedRecording, ...] = (
    PublishedRecording(
        filename="Individual_1_GX010290_120_Hz.csv",
        sha256="f83cafefdabc732d7c9430322cfc1bd243fd666f322eba3700d622b0d0b49a58",
        metadata=RecordingMetadata(
            name="Individual 1", key="individual_1", rate_hz=120.0, mass_kg=30.0, l0_m=0.50,
            limb_mapping=HEADER_MAPPING,
        ),
        header_limbs=("LF", "RF", "LH", "RH"),
    ),
    PublishedRecording(
        filename="Individual_2_GX010293_125_Hz.csv",
        sha256="10df1d1b1702b69febd7e7b96a099f5d97dde5515df65426bbbb4258a74dc8d6",
        metadata=RecordingMetadata(
            name="Individual 2", key="individual_2", rate_hz=125.0, mass_kg=25.0, l0_m=0.48,
            limb_mapping=MIRRORED_MAPPING,
        ),
        header_limbs=("RF", "LF", "RH", "LH"),
    ),
)


def published(filename: str | Path) -> PublishedRecording | None:
    """The published recording whose file name matches ``filename``'s, else None."""
    name = Path(filename).name
    return next((p for p in PUBLISHED if p.filename == name), None)


def sidecar_path(path: str | Path) -> Path | None:
    """The TOML sidecar of a recording (``x.toml`` or ``x.csv.toml``), or None if there is none."""
    path = Path(path)
    for candidate in (path.with_suffix(".toml"), path.with_name(path.name + ".toml")):
        if candidate.is_file():
            return candidate
    return None


def _limb_mapping(choice: LimbChoice | None, default: Mapping[str, str], where: str) -> Mapping[str, str]:
    if choice is None or choice == "published":
        return default
    if choice == "header":
        return HEADER_MAPPING
    if isinstance(choice, Mapping):
        return choice
    raise RecordingError(f"{where}: limb mapping must be 'published', 'header' or a table of LH/LF/RF/RH, got {choice!r}")


def _read_sidecar(path: Path) -> dict[str, object]:
    try:
        with path.open("rb") as fh:
            table = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise RecordingError(f"{path}: not valid TOML ({exc})") from None
    known = {"name", "rate_hz", "mass_kg", "l0_m", "limbs", "force_zero_percentile", "g", "imu"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise RecordingError(f"{path}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(known))}")
    return table


def resolve_metadata(
    path: str | Path,
    *,
    rate_hz: float | None = None,
    mass_kg: float | None = None,
    l0_m: float | None = None,
    limb_mapping: LimbChoice | None = None,
    name: str | None = None,
    force_zero_percentile: float | None = None,
) -> RecordingMetadata:
    """Metadata of the recording at ``path``: registry, then sidecar, then these keywords.

    Raises:
        RecordingError: the file is not a published recording, has no sidecar, and the keywords
            do not give ``rate_hz``, ``mass_kg`` and ``l0_m``; or a sidecar is malformed.
    """
    path = Path(path)
    values: dict[str, object] = {}
    mapping_default: Mapping[str, str] = HEADER_MAPPING
    entry = published(path)
    if entry is not None:
        meta = entry.metadata
        values = {"name": meta.name, "key": meta.key, "rate_hz": meta.rate_hz, "mass_kg": meta.mass_kg, "l0_m": meta.l0_m}
        mapping_default = meta.limb_mapping
    sidecar = sidecar_path(path)
    if sidecar is not None:
        table = _read_sidecar(sidecar)
        table.pop("imu", None)  # the harness frame and label clock: read by sledmj.imu.frame
        if "limbs" in table:
            mapping_default = _limb_mapping(table.pop("limbs"), mapping_default, str(sidecar))  # type: ignore[arg-type]
        values.update(table)
    overrides = {"rate_hz": rate_hz, "mass_kg": mass_kg, "l0_m": l0_m, "name": name,
                 "force_zero_percentile": force_zero_percentile}
    values.update({k: v for k, v in overrides.items() if v is not None})
    missing = [k for k in ("rate_hz", "mass_kg", "l0_m") if k not in values]
    if missing:
        raise RecordingError(
            f"{path}: unknown recording and no metadata for it (missing {', '.join(missing)}); "
            f"pass --rate-hz, --mass-kg and --l0-m, or write a sidecar {path.with_suffix('.toml').name} "
            "with rate_hz, mass_kg and l0_m"
        )
    values.setdefault("name", path.stem)
    values.setdefault("key", _key(str(values["name"])))
    values["limb_mapping"] = _limb_mapping(limb_mapping, mapping_default, str(path))
    try:
        return RecordingMetadata(**values)  # type: ignore[arg-type]
    except TypeError as exc:
        raise RecordingError(f"{path}: bad metadata ({exc})") from None


def _key(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_") or "recording"


def with_limb_mapping(meta: RecordingMetadata, choice: LimbChoice) -> RecordingMetadata:
    """A copy of ``meta`` with a different limb mapping (``"header"`` or an explicit table)."""
    return replace(meta, limb_mapping=_limb_mapping(choice, meta.limb_mapping, meta.name))


def add_metadata_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options that give an unknown recording its metadata (used by the CLIs)."""
    group = parser.add_argument_group("metadata for recordings sledmj does not know (else a TOML sidecar)")
    group.add_argument("--rate-hz", type=float, help="nominal sample rate, Hz")
    group.add_argument("--mass-kg", type=float, help="body mass m, kg")
    group.add_argument("--l0-m", type=float, help="leg length l0, m")
    group.add_argument(
        "--limbs", default=None, metavar="published|header|LH=col,LF=col,RF=col,RH=col",
        help="which CSV column holds each limb's stance: 'published' (default; Individual 2 mirrored "
        "as in the published analysis), 'header' (by column name) or an explicit list",
    )


def parse_limbs_option(text: str | None) -> LimbChoice | None:
    """Turn the ``--limbs`` option text into a limb choice for :func:`resolve_metadata`."""
    if text is None or text in ("published", "header"):
        return text  # type: ignore[return-value]
    pairs = [item.split("=", 1) for item in text.split(",")]
    if any(len(p) != 2 for p in pairs):
        raise RecordingError(f"--limbs {text!r}: expected 'published', 'header' or LH=col,LF=col,RF=col,RH=col")
    return {k.strip(): v.strip() for k, v in pairs}
