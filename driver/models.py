"""Servo models as data: protocol, model number, control table, tick <-> degree conversion.

Adding a model (AX-18A, XL430, ...) is one :data:`MODELS` entry; nothing else branches on
the model name. Addresses, sizes, access and value ranges are from the ROBOTIS e-Manual
(see ../shared/hardware.md). The bus (:mod:`driver.bus`) and the virtual bus
(:mod:`driver.virtual`) both read everything they need about a servo from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping


@dataclass(frozen=True)
class Item:
    """One control-table entry: address, size in bytes, access ('r' or 'rw') and value range."""

    address: int
    size: int
    access: str = "rw"
    lo: int = 0
    hi: int | None = None  # None: the full range of ``size`` bytes

    @property
    def writable(self) -> bool:
        return "w" in self.access

    @property
    def max_value(self) -> int:
        return (1 << (8 * self.size)) - 1 if self.hi is None else self.hi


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
    nominal_voltage: float = 0.0  # what a healthy supply reads (virtual bus default)
    table_size: int = 0  # bytes of the control table (addresses 0 .. table_size-1)
    eeprom_end: int = 24  # addresses below are EEPROM
    eeprom_needs_torque_off: bool = False  # EEPROM writes refused while torque is on
    joint_mode: Mapping[str, int] = field(default_factory=dict)  # item -> value selecting joint mode
    # Fault kind -> bit, in the Shutdown / Alarm registers and (Protocol 1.0) the status error
    # byte or (Protocol 2.0) the Hardware Error Status register.
    fault_bits: Mapping[str, int] = field(default_factory=dict)
    baud_rates: Mapping[int, int] = field(default_factory=dict)  # Baud Rate register value -> bps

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

    def item(self, name: str) -> Item:
        try:
            return self.items[name]
        except KeyError:
            raise KeyError(f"{self.name} has no control-table item {name!r}") from None

    def has(self, name: str) -> bool:
        return name in self.items

    def speed_ticks_per_s(self, moving_speed: int) -> float:
        """Joint-mode Moving Speed register value -> ticks per second (0 = no-load maximum)."""
        units = moving_speed & 0x3FF
        rpm = self.no_load_rpm if units == 0 else min(units * self.rpm_per_speed_unit, self.no_load_rpm)
        return rpm * 6.0 / self.deg_per_tick  # rpm * 360 deg / 60 s

    def speed_units(self, rpm: float) -> int:
        """rpm -> Moving Speed register value (1..1023); 0 rpm or above the maximum -> 0 (maximum)."""
        if rpm <= 0 or rpm >= self.no_load_rpm:
            return 0
        return max(1, min(1023, round(rpm / self.rpm_per_speed_unit)))

    def baud_register(self, bps: int, tolerance: float = 0.03) -> int:
        """The Baud Rate register value closest to a bus speed (within a UART's tolerance)."""
        value, rate = min(self.baud_rates.items(), key=lambda vr: abs(vr[1] - bps), default=(None, 0))
        if value is None or abs(rate - bps) > tolerance * bps:
            raise KeyError(f"{self.name} cannot run at {bps} bps")
        return value

    def block(self, *names: str) -> tuple[int, int]:
        """(address, length) of the smallest contiguous read covering the named items."""
        items = [self.item(n) for n in names]
        start = min(i.address for i in items)
        return start, max(i.address + i.size for i in items) - start


def _items(**kw: tuple) -> Mapping[str, Item]:
    return MappingProxyType({k: Item(*v) for k, v in kw.items()})


# Instruction bytes (both protocols share the numbering where they overlap).
PING, READ, WRITE, REG_WRITE, ACTION, RESET, REBOOT = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08
SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x82, 0x83, 0x92, 0x93

R = "r"
_AX_ITEMS = _items(
    model_number=(0, 2, R), firmware=(2, 1, R), id=(3, 1, "rw", 0, 253), baud_rate=(4, 1, "rw", 0, 254),
    return_delay_time=(5, 1, "rw", 0, 254), cw_angle_limit=(6, 2, "rw", 0, 1023),
    ccw_angle_limit=(8, 2, "rw", 0, 1023), temperature_limit=(11, 1, "rw", 0, 150),
    min_voltage_limit=(12, 1, "rw", 50, 250), max_voltage_limit=(13, 1, "rw", 50, 250),
    max_torque=(14, 2, "rw", 0, 1023), status_return_level=(16, 1, "rw", 0, 2),
    alarm_led=(17, 1, "rw", 0, 127), shutdown=(18, 1, "rw", 0, 127), torque_enable=(24, 1, "rw", 0, 1),
    led=(25, 1, "rw", 0, 1), cw_compliance_margin=(26, 1), ccw_compliance_margin=(27, 1),
    cw_compliance_slope=(28, 1, "rw", 0, 254), ccw_compliance_slope=(29, 1, "rw", 0, 254),
    goal_position=(30, 2, "rw", 0, 1023), moving_speed=(32, 2, "rw", 0, 2047),
    torque_limit=(34, 2, "rw", 0, 1023), present_position=(36, 2, R), present_speed=(38, 2, R),
    present_load=(40, 2, R), present_voltage=(42, 1, R), present_temperature=(43, 1, R),
    registered=(44, 1, R), moving=(46, 1, R), lock=(47, 1, "rw", 0, 1), punch=(48, 2, "rw", 0, 1023),
)
# Factory defaults of the EEPROM/RAM (e-Manual), address -> (size, value).
_AX_DEFAULTS = {
    0: (2, 12), 2: (1, 24), 3: (1, 1), 4: (1, 1), 5: (1, 250), 6: (2, 0), 8: (2, 1023),
    11: (1, 70), 12: (1, 60), 13: (1, 140), 14: (2, 1023), 16: (1, 2), 17: (1, 36),
    18: (1, 36), 24: (1, 0), 25: (1, 0), 26: (1, 1), 27: (1, 1), 28: (1, 32), 29: (1, 32),
    30: (2, 512), 32: (2, 0), 34: (2, 1023), 36: (2, 512), 44: (1, 0), 46: (1, 0),
    47: (1, 0), 48: (2, 32),
}
_AX_INSTRUCTIONS = frozenset({PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_WRITE})
# Protocol 1.0 status error bits double as the Alarm LED / Shutdown bits.
_AX_FAULT_BITS = MappingProxyType({"input_voltage": 0, "overheating": 2, "overload": 5})

AX_12A = ServoModel(
    name="AX-12A",
    model_number=12,
    protocol=1.0,
    items=_AX_ITEMS,
    defaults=MappingProxyType(_AX_DEFAULTS),
    no_load_rpm=59.0,
    instructions=_AX_INSTRUCTIONS,
    voltage_range=(9.0, 12.0),
    nominal_voltage=11.1,
    table_size=50,
    fault_bits=_AX_FAULT_BITS,
    baud_rates=MappingProxyType({v: round(2_000_000 / (v + 1)) for v in range(255)}),  # 1 -> 1 Mbps
)

# Same control table and firmware as the AX-12A; faster gearing (e-Manual: 97 rpm at 12 V).
AX_18A = replace(AX_12A, name="AX-18A", model_number=18, defaults=MappingProxyType({**_AX_DEFAULTS, 0: (2, 18)}),
                 no_load_rpm=97.0)

XL_320 = ServoModel(
    name="XL-320",
    model_number=350,
    protocol=2.0,
    items=_items(
        model_number=(0, 2, R), firmware=(2, 1, R), id=(3, 1, "rw", 0, 252), baud_rate=(4, 1, "rw", 0, 3),
        return_delay_time=(5, 1, "rw", 0, 254), cw_angle_limit=(6, 2, "rw", 0, 1023),
        ccw_angle_limit=(8, 2, "rw", 0, 1023), control_mode=(11, 1, "rw", 1, 2),
        temperature_limit=(12, 1, "rw", 0, 150), min_voltage_limit=(13, 1, "rw", 50, 250),
        max_voltage_limit=(14, 1, "rw", 50, 250), max_torque=(15, 2, "rw", 0, 1023),
        status_return_level=(17, 1, "rw", 0, 2), shutdown=(18, 1, "rw", 0, 7),
        torque_enable=(24, 1, "rw", 0, 1), led=(25, 1, "rw", 0, 7), d_gain=(27, 1, "rw", 0, 254),
        i_gain=(28, 1, "rw", 0, 254), p_gain=(29, 1, "rw", 0, 254), goal_position=(30, 2, "rw", 0, 1023),
        moving_speed=(32, 2, "rw", 0, 2047), torque_limit=(35, 2, "rw", 0, 1023),
        present_position=(37, 2, R), present_speed=(39, 2, R), present_load=(41, 2, R),
        present_voltage=(45, 1, R), present_temperature=(46, 1, R), registered=(47, 1, R),
        moving=(49, 1, R), hardware_error_status=(50, 1, R), punch=(51, 2, "rw", 0, 1023),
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
    nominal_voltage=7.4,
    table_size=53,
    eeprom_needs_torque_off=True,
    joint_mode=MappingProxyType({"control_mode": 2}),
    fault_bits=MappingProxyType({"overload": 0, "overheating": 1, "input_voltage": 2}),
    baud_rates=MappingProxyType({0: 9600, 1: 57600, 2: 115200, 3: 1_000_000}),
)

MODELS: Mapping[str, ServoModel] = MappingProxyType({m.name: m for m in (AX_12A, AX_18A, XL_320)})
MODELS_BY_NUMBER: Mapping[int, ServoModel] = MappingProxyType({m.model_number: m for m in MODELS.values()})
FAULT_KINDS = ("overload", "overheating", "input_voltage")


def get_model(name: str) -> ServoModel:
    """The model called ``name`` (``AX-12A``, ``XL-320``); KeyError lists the known ones."""
    try:
        return MODELS[name]
    except KeyError:
        raise KeyError(f"unknown servo model {name!r} (known: {', '.join(MODELS)})") from None


def model_name(model_number: int) -> str:
    """Name of a model number, or ``model <n>`` when the table does not know it."""
    model = MODELS_BY_NUMBER.get(model_number)
    return model.name if model else f"model {model_number}"
