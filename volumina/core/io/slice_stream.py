"""The one type a study read slice by slice is handed around as (core/io/streams.py makes
them; core/resample.py stream_to_shape reads them)."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class SliceStream:
    """A 3D study's header and its slices: ``read(z)`` gives slice z (y, x) in the study's
    own type, for z = 0, 1, 2... in order (a compressed file cannot go back); ``close()``
    lets its files go."""
    shape: tuple
    dtype: np.dtype
    spacing: tuple
    origin: np.ndarray
    direction: np.ndarray
    read: Callable[[int], np.ndarray]
    close: Callable[[], None] = lambda: None
    name: str = "volume"
    modality: str = ""
    unit: str = ""
    meta: dict = field(default_factory=dict)
    path: str = ""                       # the file or folder it reads, for messages
