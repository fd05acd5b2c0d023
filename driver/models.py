"""Servo models as data: protocol, model number, control table, tick <-> degree conversion.

Adding a model (AX-18A, XL430, ...) is one :data:`MODELS` entry; nothing else branches on
the model name. Addresses and sizes are from the ROBOTIS e-Manual (see ../shared/hardware.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping


@dataclass(frozen=True)
class Item:
    """One control-table entry: address and size in bytes."""

    address: int
    size: int


@dataclass(frozen=True)
class ServoModel:
    name: str
    model_number: int
    protocol: float  # 1.0 or 2.0
    items: Mapping[str, Item]
    defaults: Mapping[int, tuple[int, int]] = field(default_factory=dict)  # address -> (size, value)
    resolution: int = 1024  # ticks over the full range
    range_deg: float = 300.0  # mechanical range of the position register
    center_tick: int = 512  # tick of joint-frame 0 deg before zero offset
    max_id: int = 252
    rpm_per_speed_unit: float = 0.111
    no_load_rpm: float = 59.0  # speed reached with Moving Speed 0 ("no control")
    instructions: frozenset[int] = frozenset()  # instruction bytes the firmware accepts
    voltage_range: tuple[float, float] = (0.0, 0.0)

    @property
    def deg_per_tick(self) -> float:
        return self.range_deg / self.resolution

    @property
    def max_tick(self) -> int:
        return self.resolution - 1

    def deg_to_tick(self, servo_deg):
        """Servo-frame degrees (0 = centre tick) to ticks, unrounded."""
        return self.center_tick + servo_deg / self.deg_per_tick

    def tick_to_deg(self, tick):
        return (tick - self.center_tick) * self.deg_per_tick

    @property
    def min_deg(self) -> float:
        """Lowest servo-frame angle (tick 0) relative to the centre tick."""
        return self.tick_to_deg(0)

    @property
    def max_deg(self) -> float:
        return self.tick_to_deg(self.max_tick)

    def item(self, name: str) -> Item:
        try:
            return self.items[name]
        except KeyError:
            raise KeyError(f"{self.name} has no control-table item {name!r}") from None


def _items(**kw: tuple[int, int]) -> Mapping[str, Item]:
    return MappingProxyType({k: Item(*v) for k, v in kw.items()})


# Instruction bytes (both protocols share the numbering where they overlap).
PING, READ, WRITE, REG_WRITE, ACTION, RESET, REBOOT = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08
SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x82, 0x83, 0x92, 0x93

AX_12A = ServoModel(
    name="AX-12A",
    model_number=12,
    protocol=1.0,
    items=_items(
        model_number=(0, 2), firmware=(2, 1), id=(3, 1), baud_rate=(4, 1),
        return_delay_time=(5, 1), cw_angle_limit=(6, 2), ccw_angle_limit=(8, 2),
        temperature_limit=(11, 1), min_voltage_limit=(12, 1), max_voltage_limit=(13, 1),
        max_torque=(14, 2), status_return_level=(16, 1), alarm_led=(17, 1),
        shutdown=(18, 1), torque_enable=(24, 1), led=(25, 1), cw_compliance_margin=(26, 1),
        ccw_compliance_margin=(27, 1), cw_compliance_slope=(28, 1), ccw_compliance_slope=(29, 1),
        goal_position=(30, 2), moving_speed=(32, 2), torque_limit=(34, 2),
        present_position=(36, 2), present_speed=(38, 2), present_load=(40, 2),
        present_voltage=(42, 1), present_temperature=(43, 1), registered=(44, 1),
        moving=(46, 1), lock=(47, 1), punch=(48, 2),
    ),
    # Factory defaults of the EEPROM/RAM (e-Manual), address -> (size, value).
    defaults=MappingProxyType({
        0: (2, 12), 2: (1, 24), 3: (1, 1), 4: (1, 1), 5: (1, 250), 6: (2, 0), 8: (2, 1023),
        11: (1, 70), 12: (1, 60), 13: (1, 140), 14: (2, 1023), 16: (1, 2), 17: (1, 36),
        18: (1, 36), 24: (1, 0), 25: (1, 0), 26: (1, 1), 27: (1, 1), 28: (1, 32), 29: (1, 32),
        30: (2, 512), 32: (2, 0), 34: (2, 1023), 36: (2, 512), 44: (1, 0), 46: (1, 0),
        47: (1, 0), 48: (2, 32),
    }),
    no_load_rpm=59.0,
    instructions=frozenset({PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_WRITE}),
    voltage_range=(9.0, 12.0),
)

XL_320 = ServoModel(
    name="XL-320",
    model_number=350,
    protocol=2.0,
    items=_items(
        model_number=(0, 2), firmware=(2, 1), id=(3, 1), baud_rate=(4, 1),
        return_delay_time=(5, 1), cw_angle_limit=(6, 2), ccw_angle_limit=(8, 2),
        control_mode=(11, 1), temperature_limit=(12, 1), min_voltage_limit=(13, 1),
        max_voltage_limit=(14, 1), max_torque=(15, 2), status_return_level=(17, 1),
        shutdown=(18, 1), torque_enable=(24, 1), led=(25, 1), d_gain=(27, 1), i_gain=(28, 1),
        p_gain=(29, 1), goal_position=(30, 2), moving_speed=(32, 2), torque_limit=(35, 2),
        present_position=(37, 2), present_speed=(39, 2), present_load=(41, 2),
        present_voltage=(45, 1), present_temperature=(46, 1), registered=(47, 1),
        moving=(49, 1), hardware_error_status=(50, 1), punch=(51, 2),
    ),
    defaults=MappingProxyType({
        0: (2, 350), 2: (1, 29), 3: (1, 1), 4: (1, 3), 5: (1, 250), 6: (2, 0), 8: (2, 1023),
        11: (1, 2), 12: (1, 65), 13: (1, 60), 14: (1, 90), 15: (2, 1023), 17: (1, 2),
        18: (1, 3), 24: (1, 0), 25: (1, 0), 27: (1, 0), 28: (1, 0), 29: (1, 32),
        30: (2, 512), 32: (2, 0), 35: (2, 1023), 37: (2, 512), 47: (1, 0), 49: (1, 0),
        50: (1, 0), 51: (2, 32),
    }),
    no_load_rpm=114.0,
    instructions=frozenset({PING, READ, WRITE, REG_WRITE, ACTION, RESET, REBOOT, SYNC_READ, SYNC_WRITE}),
    voltage_range=(6.0, 8.4),
)

MODELS: Mapping[str, ServoModel] = MappingProxyType({m.name: m for m in (AX_12A, XL_320)})
MODELS_BY_NUMBER: Mapping[int, ServoModel] = MappingProxyType({m.model_number: m for m in MODELS.values()})


def get_model(name: str) -> ServoModel:
    """The model called ``name`` (``AX-12A``, ``XL-320``); KeyError lists the known ones."""
    try:
        return MODELS[name]
    except KeyError:
        raise KeyError(f"unknown servo model {name!r} (known: {', '.join(MODELS)})") from None
