"""The renderer side of the assessment (thesis 5.3): images are rendered in batches of at
most ``k`` at a time and compared as they come, never all held at once.

``render_batch(samples) -> (len(samples), h, w, c)`` is any renderer (Volumina's GPU ray
caster in Blender, the NumPy reference in tests). ``progress(fraction)`` may return False
to cancel, which raises :class:`AnalysisCancelled` (nothing is returned, nothing is kept).
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError, VoluminaError
from .compare import difference


class AnalysisCancelled(VoluminaError):
    """The user stopped an analysis; the parameter keeps its value."""


def _batches(k):
    if not isinstance(k, (int, np.integer)) or k < 2:
        raise ParameterError("render at least 2 images per batch")


def _tick(progress, done, total):
    if progress is not None and progress(done / total) is False:
        raise AnalysisCancelled("the analysis was cancelled; nothing was changed")


def profile(render_batch, samples, k: int = 16, metric: str = "delta_e", progress=None,
            on_batch=None, **metric_options) -> np.ndarray:
    """Change between consecutive samples (n - 1 values). The last image of a batch is kept
    for the next comparison and counts towards the next batch's k."""
    changes = None
    for fraction, changes_so_far in profile_steps(render_batch, samples, k, metric, on_batch, **metric_options):
        _tick(progress, fraction, 1.0)
        changes = changes_so_far
    return changes


def profile_steps(render_batch, samples, k: int = 16, metric: str = "delta_e", on_batch=None,
                  **metric_options):
    """:func:`profile` one batch at a time: yields (fraction done, changes so far); a modal
    Blender operator steps it between events, so the user can cancel."""
    samples = list(samples)
    _batches(k)
    if len(samples) < 2:
        raise ParameterError("a change profile needs at least 2 samples")
    out = []
    prev = None
    i = 0
    while i < len(samples):
        take = k if prev is None else k - 1
        imgs = np.asarray(render_batch(samples[i:i + take]))
        held = len(imgs) + (prev is not None)
        if on_batch is not None:
            on_batch(held)
        seq = imgs if prev is None else np.concatenate([prev[None], imgs])
        if len(seq) > 1:
            out.extend(difference(seq[1:], seq[:-1], metric, **metric_options))
        prev = seq[-1].copy()
        del imgs, seq
        i += take
        yield min(i, len(samples)) / len(samples), np.array(out)


def to_reference(render_batch, reference_sample, samples, k: int = 16, metric: str = "delta_e",
                 progress=None, on_batch=None, **metric_options) -> np.ndarray:
    """Change from the reference sample's image to each sample's (the change map of a 2D
    parameter, 5.5.3)."""
    samples = list(samples)
    _batches(k)
    if not samples:
        raise ParameterError("no samples to compare")
    ref = np.asarray(render_batch([reference_sample]))[0]
    out = []
    for i in range(0, len(samples), k - 1):
        imgs = np.asarray(render_batch(samples[i:i + k - 1]))
        if on_batch is not None:
            on_batch(len(imgs) + 1)
        out.extend(difference(imgs, ref, metric, **metric_options))
        del imgs
        _tick(progress, min(i + k - 1, len(samples)), len(samples))
    return np.array(out)
