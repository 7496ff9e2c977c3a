// control_msg_test.cc -- control_msg_check(), the checks on a NAME.control
// message (executor/linux/control_msg.h): one accepted message per command,
// each rejection with its exact reason and echoed command, and crafted bytes
// that lcm-gen's decoder alone would mishandle. Spec: SYSTEM.md "Executor"
// (malformed or out-of-range control messages are rejected); executor/linux/README.md "LCM".
// Built plain and under ASan/UBSan with leak checking (`make control-msg-test`).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "control_msg.h"
#include "vsa_control_t.h"

namespace {

const char *const kName = "vsa0";
const int64_t kRunId = 0x1234567890abcdefLL;

struct Msg {
    std::string target = kName;
    int64_t run_id = kRunId;
    int command = VSA_CONTROL_T_CMD_START;
    double value = 0;
    std::string arg;
};

std::vector<uint8_t> encode(const Msg &in)
{
    vsa_control_t m;
    m.utime = 1;
    m.target = const_cast<char *>(in.target.c_str());
    m.run_id = in.run_id;
    m.command = static_cast<int8_t>(in.command);
    m.value = in.value;
    m.arg = const_cast<char *>(in.arg.c_str());
    std::vector<uint8_t> buf(vsa_control_t_encoded_size(&m));
    EXPECT_EQ(vsa_control_t_encode(buf.data(), 0, static_cast<int>(buf.size()), &m), static_cast<int>(buf.size()));
    return buf;
}

// Checks the bytes; the verdict's strings must be terminated within their buffers.
control_msg check(const std::vector<uint8_t> &bytes, int *accepted = nullptr)
{
    control_msg out;
    std::memset(&out, 0x55, sizeof out);   // nothing is left from before
    int ok = control_msg_check(bytes.data(), bytes.size(), kName, kRunId, &out);
    EXPECT_NE(std::memchr(out.reason, 0, sizeof out.reason), nullptr);
    EXPECT_NE(std::memchr(out.table_path, 0, sizeof out.table_path), nullptr);
    if (accepted) *accepted = ok;
    return out;
}

void expect_rejected(const std::vector<uint8_t> &bytes, int command, const std::string &reason)
{
    int ok = -1;
    control_msg out = check(bytes, &ok);
    EXPECT_EQ(ok, 0);
    EXPECT_EQ(out.command, command);
    EXPECT_EQ(std::string(out.reason), reason);
    EXPECT_STREQ(out.table_path, "");
}

const std::string kMalformed = "malformed control message (does not decode as vsa.control_t)";

}  // namespace

TEST(ControlMsg, EachCommandAccepted)
{
    for (int c = VSA_CONTROL_T_CMD_START; c <= VSA_CONTROL_T_CMD_FAULT_RESET; ++c) {
        Msg m;
        m.command = c;
        if (c == VSA_CONTROL_T_CMD_PERIOD) m.value = 1.5;
        if (c == VSA_CONTROL_T_CMD_SWAP_TABLE) m.arg = "/srv/tables/next.bin";
        int ok = 0;
        control_msg out = check(encode(m), &ok);
        EXPECT_EQ(ok, 1) << c << ": " << out.reason;
        EXPECT_EQ(out.command, c);
        EXPECT_STREQ(out.reason, "");
        EXPECT_EQ(out.value, m.value);
        EXPECT_EQ(std::string(out.table_path), m.arg);
    }
}

TEST(ControlMsg, ArgOfOtherCommandsIsNotATablePath)
{
    Msg m;
    m.command = VSA_CONTROL_T_CMD_HOLD;
    m.arg = "/ignored";
    int ok = 0;
    control_msg out = check(encode(m), &ok);
    EXPECT_EQ(ok, 1);
    EXPECT_STREQ(out.table_path, "");
}

TEST(ControlMsg, WrongTarget)
{
    Msg m;
    m.target = "other";
    m.command = VSA_CONTROL_T_CMD_HOLD;
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_HOLD, "wrong target 'other'");
    m.target = "";
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_HOLD, "wrong target ''");
    m.target = "vsa00";
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_HOLD, "wrong target 'vsa00'");
    m.target = std::string(300, 'x');   // echoed up to 40 bytes
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_HOLD, "wrong target '" + std::string(40, 'x') + "'");
}

TEST(ControlMsg, StaleOrWrongRunId)
{
    Msg m;
    m.run_id = 5;
    m.command = VSA_CONTROL_T_CMD_STOP;
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_STOP, "stale or wrong run_id 5");
    m.run_id = -kRunId;
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_STOP, "stale or wrong run_id " + std::to_string(-kRunId));
}

TEST(ControlMsg, UnknownCommand)
{
    for (int c : {0, 9, 42, -1, -128, 127}) {
        Msg m;
        m.command = c;
        expect_rejected(encode(m), c, "unknown command " + std::to_string(c));
    }
}

TEST(ControlMsg, ValueNotFinite)
{
    for (double v : {std::nan(""), HUGE_VAL, -HUGE_VAL, 1.0000001e9, -2e9}) {
        Msg m;
        m.command = VSA_CONTROL_T_CMD_START;   // ignored, but must still be finite
        m.value = v;
        expect_rejected(encode(m), VSA_CONTROL_T_CMD_START, "value not finite");
    }
    Msg m;
    m.value = -1e9;   // the bound itself is accepted
    int ok = 0;
    check(encode(m), &ok);
    EXPECT_EQ(ok, 1);
}

TEST(ControlMsg, PeriodOutOfRange)
{
    Msg m;
    m.command = VSA_CONTROL_T_CMD_PERIOD;
    m.value = 0;
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_PERIOD, "period 0 s out of range (0, 86400]");
    m.value = -0.5;
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_PERIOD, "period -0.5 s out of range (0, 86400]");
    m.value = 86400.5;
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_PERIOD, "period 86400.5 s out of range (0, 86400]");
    m.value = 86400;
    int ok = 0;
    control_msg out = check(encode(m), &ok);
    EXPECT_EQ(ok, 1);
    EXPECT_EQ(out.value, 86400.0);
}

TEST(ControlMsg, SwapPath)
{
    Msg m;
    m.command = VSA_CONTROL_T_CMD_SWAP_TABLE;
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_SWAP_TABLE, "swap without a table path");
    m.arg = std::string(CONTROL_MSG_PATH_MAX, 'p');
    expect_rejected(encode(m), VSA_CONTROL_T_CMD_SWAP_TABLE, "swap table path longer than 4095 bytes");
    m.arg.pop_back();   // 4095 bytes: fits with its NUL
    int ok = 0;
    control_msg out = check(encode(m), &ok);
    EXPECT_EQ(ok, 1);
    EXPECT_EQ(std::string(out.table_path), m.arg);
}

TEST(ControlMsg, ChecksInOrder)
{
    Msg m;   // everything wrong: the target is reported
    m.target = "other";
    m.run_id = 1;
    m.command = 99;
    m.value = std::nan("");
    expect_rejected(encode(m), 99, "wrong target 'other'");
    m.target = kName;
    expect_rejected(encode(m), 99, "stale or wrong run_id 1");
    m.run_id = kRunId;
    expect_rejected(encode(m), 99, "unknown command 99");
}

TEST(ControlMsg, Undecodable)
{
    expect_rejected({}, -1, kMalformed);
    expect_rejected({1, 2, 3, 4, 5, 6, 7}, -1, kMalformed);   // rtctl garbage
    std::vector<uint8_t> good = encode(Msg());
    std::vector<uint8_t> b = good;
    b[0] ^= 1;   // another type's fingerprint
    expect_rejected(b, -1, kMalformed);
    for (size_t n = 0; n < good.size(); ++n)   // every truncation, including inside a string
        expect_rejected(std::vector<uint8_t>(good.begin(), good.begin() + n), -1, kMalformed);
    b = good;
    b.resize(CONTROL_MSG_MAX_BYTES + 1);   // too large, even if it would decode
    expect_rejected(b, -1, kMalformed);
    b = good;
    b.resize(CONTROL_MSG_MAX_BYTES);   // trailing bytes are ignored
    int ok = 0;
    check(b, &ok);
    EXPECT_EQ(ok, 1);
}

// The target's length prefix is at offset 16 (control_msg.h); "vsa0" is 5 bytes with its NUL.
TEST(ControlMsg, CraftedStringLengthsAreMalformed)
{
    std::vector<uint8_t> good = encode(Msg());
    auto with_length = [&](uint32_t n) {
        std::vector<uint8_t> b = good;
        b[16] = n >> 24, b[17] = n >> 16, b[18] = n >> 8, b[19] = n;
        return b;
    };
    expect_rejected(with_length(0xfffffff0u), -1, kMalformed);   // negative: lcm-gen would memcpy ~2^64 bytes
    expect_rejected(with_length(0x7fffffffu), -1, kMalformed);   // would allocate 2 GiB
    expect_rejected(with_length(0), -1, kMalformed);             // no room for the NUL
    expect_rejected(with_length(4), -1, kMalformed);             // "vsa0" without its NUL
    std::vector<uint8_t> b = good;
    b[20 + 4] = 'X';                                            // NUL of "vsa0" overwritten
    expect_rejected(b, -1, kMalformed);
    b = good;
    b.back() = 'X';                                             // arg "" without its NUL
    expect_rejected(b, -1, kMalformed);
}

TEST(ControlMsg, EmbeddedNulEndsTheString)
{
    // As the decoder gives strings to C: "vsa0\0junk" (length prefix 10) is the target "vsa0".
    std::vector<uint8_t> b = encode(Msg());
    const char t[] = "vsa0\0junk";
    std::vector<uint8_t> c(b.begin(), b.begin() + 20);
    c[19] = sizeof t;
    c.insert(c.end(), t, t + sizeof t);
    c.insert(c.end(), b.begin() + 25, b.end());
    int ok = 0;
    check(c, &ok);
    EXPECT_EQ(ok, 1);
}
