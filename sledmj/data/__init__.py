"""Field recordings: finding, fetching and reading the sled-dog CSV files.

* :func:`load_recording` -> :class:`Recording` (stance in ``LH, LF, RF, RH`` order, tension in N
  and in m g, IMU channels, metadata);
* :mod:`sledmj.data.registry` -- the two published recordings and metadata for other files;
* :func:`data_dir`, :func:`published_paths` -- where recordings are looked for;
* :func:`fetch` -- download the published files (``python -m sledmj.data fetch``).
"""

from sledmj.data.fetch import fetch
from sledmj.data.locate import cache_dir, data_dir, published_paths
from sledmj.data.recording import Recording, load_recording
from sledmj.data.registry import LIMBS, PUBLISHED, RecordingMetadata, resolve_metadata

__all__ = [
    "LIMBS",
    "PUBLISHED",
    "Recording",
    "RecordingMetadata",
    "cache_dir",
    "data_dir",
    "fetch",
    "load_recording",
    "published_paths",
    "resolve_metadata",
]
