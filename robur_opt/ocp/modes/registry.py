"""The periodic OCP's modes by name.  Each mode's module registers its class (:func:`register_mode`) with
the settings that choose it, so a new mode is one file (and its import in :mod:`robur_opt.ocp.modes`);
:func:`mode_for` picks the mode the settings choose, :func:`mode_named` builds one by name.  A mode object
may also be passed in directly (``PeriodicFlightOCP.of(mode, transcription)``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from robur_opt.errors import UserInputError

if TYPE_CHECKING:
    from robur_opt.models.dynamics import FlightModel
    from robur_opt.ocp.flight_settings import FlightOCPSettings, Seed
    from robur_opt.ocp.modes.base import FlightMode

DEFAULT_MODE = "free_joints"
ModeClass = TypeVar("ModeClass", bound=type)


@dataclass(frozen=True)
class RegisteredMode:
    """A mode's ``name``, its class, which settings choose it and what it solves."""

    name: str
    mode: type
    chooses: Callable[[FlightOCPSettings], bool]
    description: str


_MODES: dict[str, RegisteredMode] = {}


def register_mode(name: str, description: str,
                  chooses: Callable[[FlightOCPSettings], bool] = lambda settings: False
                  ) -> Callable[[ModeClass], ModeClass]:
    """Register the decorated mode class as ``name``; ``chooses(settings)``: whether those settings ask for
    it (never, for a mode built with options of its own, such as the mechanism)."""
    def register(cls: ModeClass) -> ModeClass:
        if name in _MODES and _MODES[name].mode is not cls:
            raise ValueError(f"two modes registered as {name!r}: {_MODES[name].mode.__name__} and {cls.__name__}")
        _MODES[name] = RegisteredMode(name, cls, chooses, description)
        cls.mode_name = name
        return cls
    return register


def unregister_mode(name: str) -> None:
    """Remove the mode ``name`` (a test's or a plug-in's own)."""
    _MODES.pop(name, None)


def registered_modes() -> dict[str, RegisteredMode]:
    """Every registered mode, by name, in registration order."""
    return dict(_MODES)


def mode_for(model: FlightModel, settings: FlightOCPSettings, seed: Seed) -> FlightMode:
    """The mode ``settings`` choose (:data:`DEFAULT_MODE` when none does; refused when two do)."""
    chosen = [entry for entry in _MODES.values() if entry.chooses(settings)]
    if len(chosen) > 1:
        raise UserInputError(f"the settings choose the modes {', '.join(e.name for e in chosen)}: at most one")
    return (chosen[0] if chosen else _MODES[DEFAULT_MODE]).mode(model, settings, seed)


def mode_named(name: str, model: FlightModel, settings: FlightOCPSettings, seed: Seed, **options: Any) -> FlightMode:
    """The mode registered as ``name``, built with the mode's own ``options`` (e.g. the mechanism's
    ``mechanism=MechanismSettings(...)``)."""
    if name not in _MODES:
        raise UserInputError(f"mode {name!r} must be one of {', '.join(_MODES)}")
    return _MODES[name].mode(model, settings, seed, **options)
