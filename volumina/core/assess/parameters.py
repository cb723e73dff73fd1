"""Parameters the assessment can vary (thesis 5.5): a registry of them, and the moves of a
1D transfer function's control points. Trees' thresholds and weights are numbered by
core/transfer_tree.py (its one canonical order), not here."""
from __future__ import annotations

from ..transfer import TransferFunction1D
from ..vocabulary import Term, Vocabulary

# What the graph slider can analyse; ``unit`` is the parameter's own, ``value`` its default
# range where it has a fixed one (others come from the study or its transfer function).
ASSESSABLE = Vocabulary("assessable parameter", [
    Term("step_size", "Step size", "Ray-casting step (thesis 2.2.2), in voxels", "voxels", (0.25, 4.0)),
    Term("opacity_scale", "Opacity", "The study's opacity scale (multiplies extinction)", "", (0.05, 4.0)),
    Term("outline", "Outline width", "Outline thickness T of Eq. 3.12", "mm", (0.5, 10.0)),
    Term("tf_x", "Point position", "A transfer-function control point's data value", ""),
    Term("tf_opacity", "Point opacity", "A transfer-function control point's opacity", "", (0.0, 1.0)),
    Term("threshold", "Threshold", "A threshold of a transfer-function tree (Eq. 3.8)", ""),
    Term("weight", "Weight", "A weight of a transfer-function tree (Eq. 3.10-3.11)", "", (0.0, 4.0)),
    Term("lens_radius", "Lens radius", "The radius of the segmentation lens (Fig. 3.16)", "mm", (1.0, 150.0)),
])


def move_point(tf: TransferFunction1D, index: int, x: float | None = None,
               opacity: float | None = None) -> TransferFunction1D:
    """``tf`` with opacity control point ``index`` moved (see
    :meth:`TransferFunction1D.with_point`)."""
    return tf.with_point(index, x=x, opacity=opacity)
