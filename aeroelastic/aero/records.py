"""Fast construction of the frozen dataclasses a time step returns (states, loads).

A frozen dataclass's ``__init__`` sets every field by ``object.__setattr__``: ~0.25 us a field,
~5 us for :class:`~aeroelastic.aero.kinematics.SectionLoads`, a few percent of an aero step.
:func:`record` fills the instance dictionary in one call instead (same object: equal, frozen,
``dataclasses.replace`` works); for the classes without ``__post_init__`` and defaults that
need computing, i.e. plain records.
"""
from __future__ import annotations

from dataclasses import fields

_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def record(cls, *values):
    """``cls(*values)`` for a frozen dataclass ``cls`` without ``__post_init__``, every field
    given in order."""
    names = _FIELD_NAMES.get(cls)
    if names is None:
        if hasattr(cls, "__post_init__") or not getattr(cls, "__dataclass_params__").frozen:
            raise TypeError(f"record: {cls.__name__} must be a frozen dataclass without __post_init__")
        names = _FIELD_NAMES[cls] = tuple(f.name for f in fields(cls))
    obj = object.__new__(cls)
    obj.__dict__.update(zip(names, values, strict=True))
    return obj
