"""Named choices, each list defined once by the module that owns it (presets, engines,
cardiac parameters, mappings, color ranges, metrics, filters...).

A :class:`Vocabulary` is an ordered registry name -> :class:`Term` (label, description,
unit and the object the name stands for). Blender enum items (``enum_items``) and command-
line choices (``names``) are derived from it, so no list of names is written twice, and an
unknown name gets one message that lists the valid ones.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

from .errors import ParameterError


@dataclass(frozen=True)
class Term:
    """One choice: ``name`` (used in the CLI, JSON and as the Blender enum identifier),
    ``label`` (what a person reads), a one-line ``description``, a ``unit`` where the choice
    is a quantity, and ``value``: the function, preset or setting it stands for."""
    name: str
    label: str
    description: str = ""
    unit: str = ""
    value: object = None


class Vocabulary(Mapping):
    """An ordered, read-only registry of :class:`Term` by name; ``what`` names the kind of
    choice in error messages ("transfer-function preset")."""

    def __init__(self, what: str, terms):
        self.what = what
        self._terms = {}
        for t in terms:
            if t.name in self._terms:
                raise ValueError(f"{what}: '{t.name}' is defined twice")
            self._terms[t.name] = t

    def __getitem__(self, name: str) -> Term:
        try:
            return self._terms[name]
        except (KeyError, TypeError):
            raise ParameterError(f"unknown {self.what} '{name}'; choose {', '.join(self._terms)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._terms)

    def __len__(self) -> int:
        return len(self._terms)

    def __contains__(self, name) -> bool:
        return name in self._terms

    def names(self) -> tuple:
        """The names in order (command-line ``choices``)."""
        return tuple(self._terms)

    def value(self, name: str):
        """The object ``name`` stands for (an unknown name is a ParameterError)."""
        return self[name].value

    def enum_items(self, names=None) -> list:
        """Blender EnumProperty items (identifier, label, description), all or ``names``."""
        return [(t.name, t.label, t.description + (f" ({t.unit})" if t.unit else ""))
                for t in self._terms.values() if names is None or t.name in names]
