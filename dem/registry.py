"""Laws looked up by name: one :class:`Registry` per law family, and the check of a named option.

A family (contact law here; drag, added mass and fluid-velocity source in
hybrid.forces) keeps its laws in one registry, keyed by the name a case file
gives.  A law registers itself where it is defined, which is all a new law
touches besides its own module (as LAMMPS GRANULAR's one-row
gran_sub_mod_register.cpp, or py-pde's solvers registered by name):

    DRAG_LAWS = Registry("drag law")

    @DRAG_LAWS.register("stokes")
    class StokesDrag: ...

    DRAG_LAWS["stokes"]        # the class; an unknown name raises UnknownLaw

Names are exact: lower-case words (``[a-z][a-z0-9_-]*``), never folded, so
that the name in a case file, a message and the documentation is one
spelling.  A near miss ("RPY", "dalavalle") is refused with the allowed names
and a hint.  What a registered object must provide is its family's
``typing.Protocol`` (hybrid.forces.drag.DragLaw, hybrid.forces.source.SourceFactory,
dem.submodels' one per sub-model kind), given to the registry: a law that lacks a member
is refused at registration with a TypeError naming what it lacks.
"""
from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Iterator
from typing import Callable, Generic, Protocol, TypeVar

T = TypeVar("T")

#: a registered name: a lower-case word, with digits, "_" or "-" after the first letter
NAME = re.compile(r"[a-z][a-z0-9_-]*")


class UnknownLaw(ValueError):
    """A name that no law of the family is registered under."""


def choice_message(what: str, value, choices: Iterable[str]) -> str:
    """"<what> = 'x' is not one of 'a', 'b'", and a hint for a near miss (case or spelling)."""
    choices = tuple(choices)
    text = f"{what} = {value!r} is not one of {', '.join(map(repr, choices))}"
    if isinstance(value, str):
        folded = [c for c in choices if c.lower() == value.lower()]
        near = difflib.get_close_matches(value, choices, n=1)
        if folded:
            text += f" (names are exact and lower case: did you mean {folded[0]!r}?)"
        elif near:
            text += f" (did you mean {near[0]!r}?)"
    return text


def check_choice(what: str, value, choices: Iterable[str]) -> None:
    """Raise ValueError (choice_message) unless ``value`` is one of ``choices``."""
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(choice_message(what, value, choices))


def protocol_members(protocol: type) -> tuple[str, ...]:
    """The members a ``typing.Protocol`` declares (its annotations and its methods, its
    protocol bases' included), sorted."""
    names: set[str] = set()
    for base in protocol.__mro__:
        if base is Protocol or not getattr(base, "_is_protocol", False):
            continue
        names |= set(vars(base).get("__annotations__", {}))
        names |= {k for k in vars(base) if not k.startswith("_")}
    return tuple(sorted(names))


def missing_members(law, protocol: type) -> list[str]:
    """The members of ``protocol`` that ``law`` (a class, or an object) lacks."""
    return [m for m in protocol_members(protocol) if not hasattr(law, m)]


class Registry(Generic[T]):
    """The laws of one family by name, in the order they were registered.

    family: what a law is, for messages ("drag law"); protocol: the ``typing.Protocol`` a
    registered law (a class) must satisfy, checked at registration (None: no check).
    """

    def __init__(self, family: str, protocol: type | None = None):
        self.family = family
        self.protocol = protocol
        self._laws: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator: register the decorated law under ``name`` (and return it unchanged)."""
        if not isinstance(name, str) or not NAME.fullmatch(name):
            raise ValueError(f"{self.family} name {name!r} must be a lower-case word "
                             f"({NAME.pattern})")
        if name in self._laws:
            raise ValueError(f"{self.family} {name!r} is already registered "
                             f"({self._laws[name]!r}); choose another name")

        def add(law: T) -> T:
            if self.protocol is not None:
                missing = missing_members(law, self.protocol)
                if missing:
                    raise TypeError(f"{self.family} {name!r} ({getattr(law, '__name__', law)!r}) "
                                    f"lacks {', '.join(missing)}: what a {self.family} provides "
                                    f"is {self.protocol.__module__}.{self.protocol.__name__}")
            self._laws[name] = law
            return law
        return add

    def unregister(self, name: str) -> None:
        """Remove the law registered under ``name`` (a plug-in or a test that registered one)."""
        self[name]
        del self._laws[name]

    def __getitem__(self, name: str) -> T:
        try:
            return self._laws[name]
        except (KeyError, TypeError):
            raise UnknownLaw(choice_message(self.family, name, self._laws)) from None

    def __contains__(self, name) -> bool:
        return isinstance(name, str) and name in self._laws

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._laws))

    def __len__(self) -> int:
        return len(self._laws)

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        return tuple(self._laws)

    def __repr__(self) -> str:
        return f"Registry({self.family!r}: {', '.join(self._laws)})"
