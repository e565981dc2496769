"""Command refusals of the simulated controller, numbered like ACSPL+ runtime errors.

The numbers are the simulator's own (the ACS manual's list is not public); the ACS
emulator answers ``?<code>`` and ``??<code>`` with :data:`ERROR_TEXTS`.
"""

from __future__ import annotations

E_DISABLED = 3100
E_FAULTED = 3101
E_SOFT_RIGHT = 3102
E_SOFT_LEFT = 3103
E_HARD_RIGHT = 3104
E_HARD_LEFT = 3105
E_RANGE = 3106
E_MOVING = 3107
E_NOT_HOMED = 3108
E_MAP = 3109

ERROR_TEXTS: dict[int, str] = {
    E_DISABLED: "Motor is disabled",
    E_FAULTED: "Motor fault is active, clear the fault (FCLEAR) first",
    E_SOFT_RIGHT: "Target position is beyond the right software limit",
    E_SOFT_LEFT: "Target position is beyond the left software limit",
    E_HARD_RIGHT: "Right limit switch is active",
    E_HARD_LEFT: "Left limit switch is active",
    E_RANGE: "Value is out of range",
    E_MOVING: "Command cannot be executed while the motor is moving",
    E_NOT_HOMED: "Axis is not homed",
    E_MAP: "Invalid error map",
}


class SimCommandError(Exception):
    """The simulated controller refused a command (``code`` as in :data:`ERROR_TEXTS`)."""

    def __init__(self, code: int, message: str | None = None):
        self.code = code
        self.message = message or ERROR_TEXTS.get(code, "Command refused")
        super().__init__(f"{code}: {self.message}")
