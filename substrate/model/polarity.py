"""Which way the caps face: standing on the plate (master) or cut into it (substrate)."""

from __future__ import annotations

from enum import Enum

from ..errors import DesignError
from .limits import show

__all__ = ["Polarity", "POLARITIES"]


class Polarity(str, Enum):
    """``master``: convex caps standing on the plate, like a microlens array;
    ``substrate``: concave dimples cut into it (the part moulded on the master)."""

    MASTER = "master"
    SUBSTRATE = "substrate"

    def __str__(self) -> str:
        return self.value

    @property
    def sign(self) -> float:
        """+1 where caps stand up from the plate, -1 where they are cut into it."""
        return 1.0 if self is Polarity.MASTER else -1.0

    @property
    def mirrored(self) -> bool:
        """Whether this polarity's files are drawn mirrored (x -> W - x): the master's are,
        because a cast mirrors (see :func:`substrate.model.surface.to_part_frame`)."""
        return self is Polarity.MASTER

    @property
    def other(self) -> Polarity:
        return Polarity.SUBSTRATE if self is Polarity.MASTER else Polarity.MASTER

    @classmethod
    def parse(cls, value: object, name: str = "polarity") -> Polarity:
        """The polarity named by ``value``; :class:`DesignError` naming ``name`` otherwise."""
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            raise DesignError(
                f"{name}={show(value)} must be one of {', '.join(cls)}"
            ) from None


#: the polarities, master first (the order files and tables use); each a ``str``, its name
POLARITIES: tuple[Polarity, ...] = tuple(Polarity)
