/* Names of the core enums and fault bits (see types.h). */
#include "ecav/types.h"

const char *ecav_fault_name(uint32_t bit)
{
    switch (bit) {
    case ECAV_FAULT_COMMAND_EXPIRED:
        return "command_expired";
    case ECAV_FAULT_OVERCURRENT_PEAK:
        return "overcurrent_peak";
    case ECAV_FAULT_OVERCURRENT_CONT:
        return "overcurrent_continuous";
    case ECAV_FAULT_POSITION_SENSOR:
        return "position_sensor";
    case ECAV_FAULT_SUPPLY_PRESSURE:
        return "supply_pressure";
    case ECAV_FAULT_FOLLOWING_ERROR:
        return "following_error";
    case ECAV_FAULT_BACKEND_IO:
        return "backend_io";
    case ECAV_FAULT_LOOP_OVERRUN:
        return "loop_overrun";
    case ECAV_FAULT_SENSOR:
        return "sensor";
    case ECAV_FAULT_COIL:
        return "coil";
    default:
        return "unknown";
    }
}

const char *ecav_valve_type_name(enum ecav_valve_type t)
{
    switch (t) {
    case ECAV_VALVE_POPPET:
        return "poppet";
    case ECAV_VALVE_SPOOL:
        return "spool";
    default:
        return "unknown";
    }
}
