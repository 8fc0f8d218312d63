"""Option sets of the estimators: one frozen dataclass each, built from keywords.

An estimator with many options (:class:`~sysid.estimate.spectral.WelchOptions`,
:class:`~sysid.estimate.decay.DecayOptions`,
:class:`~sysid.estimate.hammer.HammerOptions`) takes ``options=`` and the same
fields as keyword arguments; :meth:`OptionSet.build` merges the two, so the
defaults live in the dataclass and nowhere else.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Mapping

__all__ = ["OptionSet"]


class OptionSet:
    """Base of the frozen option dataclasses: keyword arguments merged into them."""

    #: Older keyword spellings still accepted, ``{old: field}``.
    _aliases: ClassVar[Mapping[str, str]] = {}
    #: The function named in the error for an unknown keyword, by default.
    _caller: ClassVar[str] = ""

    @classmethod
    def build(cls, options: Any = None, *, caller: str | None = None, **kwargs: Any):
        """``options`` (default: all defaults) with the keyword arguments replaced.

        Accepts the field names and the older spellings in ``_aliases``;
        an unknown keyword is a TypeError, as for any function.
        """
        caller = caller or cls._caller
        names = {f.name for f in dataclasses.fields(cls)}
        changes: dict[str, Any] = {}
        for key, value in kwargs.items():
            name = cls._aliases.get(key, key)
            if name not in names:
                raise TypeError(f"{caller}() got an unexpected keyword argument {key!r}")
            if name in changes:
                raise TypeError(f"{caller}() got {name!r} twice (as {key!r} and its other name)")
            changes[name] = value
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise TypeError(f"{caller}() options must be a {cls.__name__}, "
                            f"got {type(base).__name__}")
        return dataclasses.replace(base, **changes) if changes else base
