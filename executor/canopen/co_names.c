/*
 * co_names.c -- names of NMT states, EMCY codes, error register bits and SDO
 * abort codes (see co_names.h).
 */
#include "co_names.h"

#include "co_frame.h"

const char *co_nmt_state_name(uint8_t state)
{
    switch (state) {
    case CO_NMT_BOOTUP: return "BOOT-UP";
    case CO_NMT_STOPPED: return "STOPPED";
    case CO_NMT_OPERATIONAL: return "OPERATIONAL";
    case CO_NMT_PREOP: return "PRE-OPERATIONAL";
    default: return "UNKNOWN";
    }
}

static const struct { uint16_t code; const char *name; } emcy_codes[] = {
    {0x0000, "NO_ERROR"},
    {0x1000, "GENERIC"},
    {0x2310, "CONTINUOUS_OVER_CURRENT"},
    {0x3210, "DC_LINK_OVER_VOLTAGE"},
    {0x3220, "DC_LINK_UNDER_VOLTAGE"},
    {0x4210, "TEMPERATURE_DEVICE"},
    {0x4310, "TEMPERATURE_DRIVE"},
    {0x5000, "DEVICE_HARDWARE"},
    {0x5530, "DATA_STORAGE"},
    {0x6100, "INTERNAL_SOFTWARE"},
    {0x6320, "PARAMETER_ERROR"},
    {0x7300, "SENSOR"},
    {0x7305, "INCREMENTAL_SENSOR_1"},
    {0x8100, "COMMUNICATION"},
    {0x8110, "CAN_OVERRUN"},
    {0x8120, "CAN_ERROR_PASSIVE"},
    {0x8130, "HEARTBEAT_ERROR"},
    {0x8140, "RECOVERED_FROM_BUS_OFF"},
    {0x8150, "CAN_ID_COLLISION"},
    {0x8210, "PDO_LENGTH_ERROR"},
    {0x8220, "PDO_LENGTH_EXCEEDED"},
    {0x8240, "UNEXPECTED_SYNC_LENGTH"},
    {0x8250, "RPDO_TIMEOUT"},
    {0x8400, "VELOCITY_SPEED_CONTROLLER"},
    {0x8611, "FOLLOWING_ERROR"},
    {0x8612, "REFERENCE_LIMIT"},
    {0x9000, "EXTERNAL_ERROR"},
    {0xF000, "ADDITIONAL_FUNCTIONS"},
    {0xFF00, "DEVICE_SPECIFIC"},
};

const char *co_emcy_name(uint16_t code)
{
    for (unsigned i = 0; i < sizeof emcy_codes / sizeof emcy_codes[0]; ++i)
        if (emcy_codes[i].code == code) return emcy_codes[i].name;
    switch (code >> 12) {
    case 0x1: return "GENERIC";
    case 0x2: return "CURRENT";
    case 0x3: return "VOLTAGE";
    case 0x4: return "TEMPERATURE";
    case 0x5: return "DEVICE_HARDWARE";
    case 0x6: return "DEVICE_SOFTWARE";
    case 0x7: return "ADDITIONAL_MODULES";
    case 0x8: return "MONITORING";
    case 0x9: return "EXTERNAL_ERROR";
    case 0xF: return (code >> 8) == 0xFFu ? "DEVICE_SPECIFIC" : "ADDITIONAL_FUNCTIONS";
    default: return "UNKNOWN";
    }
}

const char *co_errreg_names(uint8_t reg, char *buf, unsigned n)
{
    static const char *const bit[8] = {"GENERIC", "CURRENT", "VOLTAGE", "TEMPERATURE",
                                       "COMMUNICATION", "DEVICE_PROFILE", "RESERVED", "MANUFACTURER"};
    unsigned w = 0;
    if (!n) return buf;
    buf[0] = 0;
    if (!reg) {
        const char *s = "NONE";
        while (*s && w + 1 < n) buf[w++] = *s++;
        buf[w] = 0;
        return buf;
    }
    for (unsigned b = 0; b < 8u; ++b) {
        if (!(reg & (1u << b))) continue;
        if (w && w + 1 < n) buf[w++] = '|';
        for (const char *s = bit[b]; *s && w + 1 < n; ++s) buf[w++] = *s;
    }
    buf[w] = 0;
    return buf;
}

static const struct { uint32_t code; const char *name; } aborts[] = {
    {0x05030000u, "toggle bit not alternated"},
    {0x05040000u, "SDO protocol timed out"},
    {0x05040001u, "client/server command specifier not valid or unknown"},
    {0x05040005u, "out of memory"},
    {0x06010000u, "unsupported access to an object"},
    {0x06010001u, "attempt to read a write only object"},
    {0x06010002u, "attempt to write a read only object"},
    {0x06020000u, "object does not exist in the object dictionary"},
    {0x06040041u, "object cannot be mapped to the PDO"},
    {0x06040042u, "the number and length of the objects to be mapped would exceed PDO length"},
    {0x06040043u, "general parameter incompatibility reason"},
    {0x06040047u, "general internal incompatibility in the device"},
    {0x06060000u, "access failed due to a hardware error"},
    {0x06070010u, "data type does not match, length of service parameter does not match"},
    {0x06070012u, "data type does not match, length of service parameter too high"},
    {0x06070013u, "data type does not match, length of service parameter too low"},
    {0x06090011u, "sub-index does not exist"},
    {0x06090030u, "value range of parameter exceeded"},
    {0x06090031u, "value of parameter written too high"},
    {0x06090032u, "value of parameter written too low"},
    {0x08000000u, "general error"},
    {0x08000020u, "data cannot be transferred or stored to the application"},
    {0x08000021u, "data cannot be transferred or stored because of local control"},
    {0x08000022u, "data cannot be transferred or stored because of the present device state"},
};

const char *co_abort_name(uint32_t code)
{
    for (unsigned i = 0; i < sizeof aborts / sizeof aborts[0]; ++i)
        if (aborts[i].code == code) return aborts[i].name;
    return "unknown abort code";
}

static const struct { uint16_t index; const char *name; } objects[] = {
    {0x1000, "device type"}, {0x1001, "error register"}, {0x1006, "communication cycle period"},
    {0x1008, "device name"}, {0x1015, "EMCY inhibit time"}, {0x1016, "consumer heartbeat time"},
    {0x1017, "producer heartbeat time"}, {0x1018, "identity"},
    {0x1400, "RPDO1 communication"}, {0x1401, "RPDO2 communication"}, {0x1402, "RPDO3 communication"},
    {0x1403, "RPDO4 communication"}, {0x1600, "RPDO1 mapping"}, {0x1601, "RPDO2 mapping"},
    {0x1602, "RPDO3 mapping"}, {0x1603, "RPDO4 mapping"}, {0x1800, "TPDO1 communication"},
    {0x1801, "TPDO2 communication"}, {0x1802, "TPDO3 communication"}, {0x1803, "TPDO4 communication"},
    {0x1A00, "TPDO1 mapping"}, {0x1A01, "TPDO2 mapping"}, {0x1A02, "TPDO3 mapping"}, {0x1A03, "TPDO4 mapping"},
    {0x6007, "abort connection option code"}, {0x603F, "error code"}, {0x6040, "controlword"},
    {0x6041, "statusword"}, {0x605A, "quick stop option code"}, {0x605E, "fault reaction option code"},
    {0x6060, "modes of operation"}, {0x6061, "modes of operation display"}, {0x6064, "position actual value"},
    {0x6065, "following error window"}, {0x6066, "following error time out"}, {0x607A, "target position"},
    {0x6085, "quick stop deceleration"}, {0x608F, "position encoder resolution"}, {0x6091, "gear ratio"},
    {0x6092, "feed constant"}, {0x60B1, "velocity offset"}, {0x60C2, "interpolation time period"},
    {0x6502, "supported drive modes"},
};

const char *co_object_name(uint16_t index)
{
    uint16_t i = (index >= 0x6800u && index < 0x7000u) ? (uint16_t)(index - 0x800u) : index;
    for (unsigned k = 0; k < sizeof objects / sizeof objects[0]; ++k)
        if (objects[k].index == i) return objects[k].name;
    return "object";
}
