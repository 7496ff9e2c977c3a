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
