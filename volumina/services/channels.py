"""A multichannel study's channels as the Channels list edits them: each channel's
visibility, color, window and opacity, or one channel alone (solo). Every edit rebuilds the
study's channel classification (core/channels.py: a mixture of the channels, or a color
study's own colors) in its one tree material; nothing is recomputed from the voxels."""
from __future__ import annotations

from ..core.derived import FieldOptions
from ..core.errors import VoluminaError
from .classification import attach_fields
from .study import Study
from .study_object import classify_channels


def apply_channels(study: Study) -> None:
    """The study renders its channels as their settings are now (the opacity scale kept)."""
    if not study.channels:
        raise VoluminaError(f"the study '{study.name}' has no channels")
    classify_channels(study, study.settings.opacity_scale)


def solo(study: Study, index: int) -> str:
    """Show channel ``index`` alone; when it is already alone, every channel again. Returns
    what it did, in a line."""
    items = study.settings.channels
    if not 0 <= index < len(items):
        raise VoluminaError(f"the study has {len(items)} channel(s); there is no channel {index + 1}")
    alone = items[index].visible and sum(c.visible for c in items) == 1
    live, study.settings.channels_live = study.settings.channels_live, False
    try:
        for k, item in enumerate(items):
            item.visible = alone or k == index
    finally:
        study.settings.channels_live = live
    apply_channels(study)
    return "every channel shown" if alone else f"channel '{items[index].name}' shown alone"


def set_channels(study: Study, visible=None, colors=None, windows=None) -> None:
    """Set channels by name or number from 1 (the command line's --channels,
    --channel-color, --channel-window): ``visible`` the channels shown (the others hidden),
    ``colors`` {channel: (r, g, b) display sRGB 0-1}, ``windows`` {channel: (lo, hi)}."""
    items = study.settings.channels
    if not items:
        raise VoluminaError(f"--channels, --channel-color and --channel-window are for multichannel studies; "
                            f"'{study.name}' has one value per voxel")
    live, study.settings.channels_live = study.settings.channels_live, False
    try:
        if visible is not None:
            shown = {channel_number(study, c) for c in visible}
            for k, item in enumerate(items):
                item.visible = k in shown
        for key, rgb in (colors or {}).items():
            items[channel_number(study, key)].color = tuple(rgb)
        for key, (lo, hi) in (windows or {}).items():
            if not hi > lo:
                raise VoluminaError(f"the window of channel {key} is {lo:g} to {hi:g}; its top must lie above "
                                    "its bottom")
            items[channel_number(study, key)].window = (lo, hi)
    finally:
        study.settings.channels_live = live
    apply_channels(study)


def channel_number(study: Study, key) -> int:
    """The channel (from 0) that ``key`` names: its name, or its number from 1."""
    items = study.settings.channels
    names = [c.name for c in items]
    text = str(key).strip()
    if text in names:
        return names.index(text)
    if text.isdigit() and 1 <= int(text) <= len(items):
        return int(text) - 1
    raise VoluminaError(f"the study has no channel '{text}'; its channels: "
                        + ", ".join(f"{k + 1} '{n}'" for k, n in enumerate(names)))


def set_background(context, study: Study, rgb) -> str:
    """A color study's background picked (display RGB 0-1, as the color picker gives it):
    its distance in color is computed anew (core/channels.py background_distance) and
    the study cut there. Returns what it did, in a line."""
    if not study.true_color:
        raise VoluminaError(f"a background color is for color studies; '{study.name}' is not one")
    top = max(c["range"][1] for c in study.channels[:3])
    top = 255.0 if top <= 255 else 65535.0 if top <= 65535 else float(top)
    stored = tuple(float(v) * top for v in rgb)
    attach_fields(context, study, ["color_distance"], FieldOptions(background=stored))
    study.background = stored
    apply_channels(study)
    return "the background is " + ", ".join(f"{v:.0f}" for v in stored)
