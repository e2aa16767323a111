"""Which ECU runs which controller: the ECU map that ``mbd codegen`` generates ``generated_c/`` from
(``codegen.ecu`` says what an ECU is)."""
from __future__ import annotations

from codegen.ecu import ECU, ECUComponent
from codegen.profiles import CORTEX_M4
from models.cruise_control import TS, cruise_controller

__all__ = ["ECU", "ECUComponent", "ECUS"]

#: the ECUs of the vehicle, by name
ECUS: dict[str, ECU] = {
    "adas": ECU("adas", CORTEX_M4.with_base_rate(0.01), (ECUComponent(cruise_controller, TS),),
                description="driver assistance: the cruise controller"),
}
