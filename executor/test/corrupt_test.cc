// corrupt_test.cc -- the reader refuses every single-bit flip, every truncation
// and every header field set to an absurd value, each with the right code.
// Spec: SYSTEM.md "Lookup table" (bad tables are refused, nothing runs);
// issue 5 "Tests and robustness".
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>

#include "test_paths.h"
#include "vsa_crc32.h"

using namespace vsatest;

namespace {

const std::vector<uint8_t> &valid(char which)
{
    static std::vector<uint8_t> a = build_table('A'), b = build_table('B');
    return which == 'A' ? a : b;
}

vsa_table_status open_(const std::vector<uint8_t> &t, vsa_table_diag *dg = nullptr)
{
    vsa_table tab;
    return vsa_table_open(&tab, t.data(), t.size(), dg);
}

void fix_crc(std::vector<uint8_t> &t)
{
    if (t.size() < 4) return;
    vsa_put_le32(t.data() + t.size() - 4, vsa_crc32(t.data(), t.size() - 4));
}

bool is_structural(vsa_table_status s)
{
    return s == VSA_TABLE_ERR_MAGIC || s == VSA_TABLE_ERR_VERSION || s == VSA_TABLE_ERR_HEADER_SIZE ||
           s == VSA_TABLE_ERR_CHANNEL_COUNT || s == VSA_TABLE_ERR_INTERP_KIND || s == VSA_TABLE_ERR_KNOT_COUNT ||
           s == VSA_TABLE_ERR_FILE_SIZE || s == VSA_TABLE_ERR_TRUNCATED || s == VSA_TABLE_ERR_TRAILING;
}

}  // namespace

TEST(Corrupt, ValidTablesOpen)
{
    EXPECT_EQ(open_(valid('A')), VSA_TABLE_OK);
    EXPECT_EQ(open_(valid('B')), VSA_TABLE_OK);
}

TEST(Corrupt, EverySingleBitFlipIsRefused)
{
    for (char which : {'A', 'B'}) {
        std::vector<uint8_t> t = valid(which);
        size_t crc_refusals = 0, structural = 0;
        for (size_t byte = 0; byte < t.size(); byte++) {
            for (int bit = 0; bit < 8; bit++) {
                t[byte] ^= uint8_t(1u << bit);
                vsa_table_diag dg;
                vsa_table_status s = open_(t, &dg);
                if (byte < VSA_TOFF_FLAGS) {
                    // structural fields are checked before the CRC: a specific code
                    ASSERT_TRUE(is_structural(s)) << "byte " << byte << " bit " << bit << ": " << vsa_table_status_name(s);
                    structural++;
                } else {
                    ASSERT_EQ(s, VSA_TABLE_ERR_CRC) << "byte " << byte << " bit " << bit;
                    crc_refusals++;
                }
                t[byte] ^= uint8_t(1u << bit);
            }
        }
        EXPECT_EQ(open_(t), VSA_TABLE_OK);
        EXPECT_EQ(crc_refusals + structural, t.size() * 8);
    }
}

TEST(Corrupt, EveryTruncationIsRefusedAsTruncated)
{
    const std::vector<uint8_t> &t = valid('B');
    for (size_t len = 0; len < t.size(); len++) {
        vsa_table tab;
        // a fresh copy of exactly len bytes, so ASan catches any read beyond it
        std::vector<uint8_t> part(t.begin(), t.begin() + len);
        ASSERT_EQ(vsa_table_open(&tab, len ? part.data() : t.data(), len, nullptr), VSA_TABLE_ERR_TRUNCATED)
            << "length " << len;
        ASSERT_EQ(tab.knots, nullptr);
    }
    std::vector<uint8_t> longer = t;
    longer.push_back(0);
    EXPECT_EQ(open_(longer), VSA_TABLE_ERR_TRAILING);
}

TEST(Corrupt, NullArguments)
{
    vsa_table tab;
    EXPECT_EQ(vsa_table_open(nullptr, valid('A').data(), valid('A').size(), nullptr), VSA_TABLE_ERR_NULL);
    EXPECT_EQ(vsa_table_open(&tab, nullptr, 100, nullptr), VSA_TABLE_ERR_NULL);
}

TEST(Corrupt, MessagesAreDistinct)
{
    for (int a = 0; a < VSA_TABLE_STATUS_COUNT; a++) {
        EXPECT_GT(std::strlen(vsa_table_strerror(vsa_table_status(a))), 5u);
        for (int b = a + 1; b < VSA_TABLE_STATUS_COUNT; b++)
            EXPECT_STRNE(vsa_table_strerror(vsa_table_status(a)), vsa_table_strerror(vsa_table_status(b)));
    }
    EXPECT_STREQ(vsa_table_strerror(vsa_table_status(999)), "unknown table status");
}

namespace {

struct Mutation {
    std::string what;
    std::function<void(std::vector<uint8_t> &)> apply;
    vsa_table_status expect;
};

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

void f64(std::vector<uint8_t> &t, size_t off, double v) { vsa_put_le_f64(t.data() + off, v); }
void u32(std::vector<uint8_t> &t, size_t off, uint32_t v) { vsa_put_le32(t.data() + off, v); }
void u16(std::vector<uint8_t> &t, size_t off, uint16_t v) { vsa_put_le16(t.data() + off, v); }
size_t ch(int c, size_t field) { return VSA_TABLE_FILE_HEADER_SIZE + c * VSA_TABLE_CHANNEL_DESC_SIZE + field; }

std::vector<Mutation> mutations(const std::vector<uint8_t> &t)
{
    const uint32_t n = vsa_le32(t.data() + VSA_TOFF_KNOT_COUNT);
    const size_t phases = VSA_TABLE_HEADER_SIZE, knots = phases + 4 * n;
    std::vector<Mutation> m = {
        {"magic", [](auto &b) { b[3] = 'X'; }, VSA_TABLE_ERR_MAGIC},
        {"version 0", [](auto &b) { u16(b, VSA_TOFF_VERSION, 0); }, VSA_TABLE_ERR_VERSION},
        {"version 2", [](auto &b) { u16(b, VSA_TOFF_VERSION, 2); }, VSA_TABLE_ERR_VERSION},
        {"version 65535", [](auto &b) { u16(b, VSA_TOFF_VERSION, 65535); }, VSA_TABLE_ERR_VERSION},
        {"header_size 0", [](auto &b) { u16(b, VSA_TOFF_HEADER_SIZE, 0); }, VSA_TABLE_ERR_HEADER_SIZE},
        {"header_size 65535", [](auto &b) { u16(b, VSA_TOFF_HEADER_SIZE, 65535); }, VSA_TABLE_ERR_HEADER_SIZE},
        {"channel_count 0", [](auto &b) { u16(b, VSA_TOFF_CHANNEL_COUNT, 0); }, VSA_TABLE_ERR_CHANNEL_COUNT},
        {"channel_count 7", [](auto &b) { u16(b, VSA_TOFF_CHANNEL_COUNT, 7); }, VSA_TABLE_ERR_CHANNEL_COUNT},
        {"channel_count 65535", [](auto &b) { u16(b, VSA_TOFF_CHANNEL_COUNT, 65535); }, VSA_TABLE_ERR_CHANNEL_COUNT},
        {"interp 0", [](auto &b) { u16(b, VSA_TOFF_INTERP, 0); }, VSA_TABLE_ERR_INTERP_KIND},
        {"interp 2", [](auto &b) { u16(b, VSA_TOFF_INTERP, 2); }, VSA_TABLE_ERR_INTERP_KIND},
        {"knot_count 0", [](auto &b) { u32(b, VSA_TOFF_KNOT_COUNT, 0); }, VSA_TABLE_ERR_KNOT_COUNT},
        {"knot_count 3", [](auto &b) { u32(b, VSA_TOFF_KNOT_COUNT, 3); }, VSA_TABLE_ERR_KNOT_COUNT},
        {"knot_count max+1", [](auto &b) { u32(b, VSA_TOFF_KNOT_COUNT, VSA_MAX_KNOTS + 1); }, VSA_TABLE_ERR_KNOT_COUNT},
        {"knot_count 2^32-1", [](auto &b) { u32(b, VSA_TOFF_KNOT_COUNT, 0xFFFFFFFFu); }, VSA_TABLE_ERR_KNOT_COUNT},
        {"knot_count n-1", [n](auto &b) { u32(b, VSA_TOFF_KNOT_COUNT, n - 1); }, VSA_TABLE_ERR_FILE_SIZE},
        {"knot_count n+1", [n](auto &b) { u32(b, VSA_TOFF_KNOT_COUNT, n + 1); }, VSA_TABLE_ERR_FILE_SIZE},
        {"file_size 0", [](auto &b) { u32(b, VSA_TOFF_FILE_SIZE, 0); }, VSA_TABLE_ERR_FILE_SIZE},
        {"file_size +1", [](auto &b) { u32(b, VSA_TOFF_FILE_SIZE, uint32_t(b.size() + 1)); }, VSA_TABLE_ERR_FILE_SIZE},
        {"file_size 2^32-1", [](auto &b) { u32(b, VSA_TOFF_FILE_SIZE, 0xFFFFFFFFu); }, VSA_TABLE_ERR_FILE_SIZE},
        {"flags", [](auto &b) { u32(b, VSA_TOFF_FLAGS, 1); }, VSA_TABLE_ERR_RESERVED},
        {"reserved", [](auto &b) { u32(b, VSA_TOFF_RESERVED, 0x80000000u); }, VSA_TABLE_ERR_RESERVED},
        {"cost NaN", [](auto &b) { f64(b, VSA_TOFF_COST, kNaN); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"cost inf", [](auto &b) { f64(b, VSA_TOFF_COST, -kInf); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance 0", [](auto &b) { f64(b, VSA_TOFF_TOLERANCE, 0.0); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance -1", [](auto &b) { f64(b, VSA_TOFF_TOLERANCE, -1.0); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance 1e9", [](auto &b) { f64(b, VSA_TOFF_TOLERANCE, 1e9); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance NaN", [](auto &b) { f64(b, VSA_TOFF_TOLERANCE, kNaN); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"max_error NaN", [](auto &b) { f64(b, VSA_TOFF_MAX_ERROR, kNaN); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"max_error -1", [](auto &b) { f64(b, VSA_TOFF_MAX_ERROR, -1.0); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"knot phase 0 not zero", [phases](auto &b) { u32(b, phases, 1); }, VSA_TABLE_ERR_KNOT_PHASE},
        {"knot phases equal", [phases](auto &b) { u32(b, phases + 8, vsa_le32(b.data() + phases + 4)); },
         VSA_TABLE_ERR_KNOT_PHASE},
        {"knot phases decreasing",
         [phases, n](auto &b) { u32(b, phases + 4 * (n - 1), vsa_le32(b.data() + phases + 4 * (n - 2)) - 1); },
         VSA_TABLE_ERR_KNOT_PHASE},
    };
    for (int c = 0; c < 6; c++) {
        auto C = [c](size_t f) { return ch(c, f); };
        std::string s = "channel " + std::to_string(c) + " ";
        auto add = [&](const std::string &w, std::function<void(std::vector<uint8_t> &)> f, vsa_table_status e) {
            m.push_back({s + w, f, e});
        };
        add("name", [C](auto &b) { b[C(VSA_COFF_NAME) + 1] = 'x'; }, VSA_TABLE_ERR_CHANNEL_META);
        add("name padding", [C](auto &b) { b[C(VSA_COFF_NAME) + 7] = 'x'; }, VSA_TABLE_ERR_CHANNEL_META);
        add("kind 0", [C](auto &b) { b[C(VSA_COFF_KIND)] = 0; }, VSA_TABLE_ERR_CHANNEL_META);
        add("kind 255", [C](auto &b) { b[C(VSA_COFF_KIND)] = 255; }, VSA_TABLE_ERR_CHANNEL_META);
        add("unit 2", [C](auto &b) { b[C(VSA_COFF_UNIT)] = 2; }, VSA_TABLE_ERR_CHANNEL_META);
        add("joint 0", [C](auto &b) { b[C(VSA_COFF_JOINT)] = 0; }, VSA_TABLE_ERR_CHANNEL_META);
        add("joint 9", [C](auto &b) { b[C(VSA_COFF_JOINT)] = 9; }, VSA_TABLE_ERR_CHANNEL_META);
        add("reserved byte", [C](auto &b) { b[C(VSA_COFF_RESERVED)] = 1; }, VSA_TABLE_ERR_RESERVED);
        add("winding +1000", [C](auto &b) { u32(b, C(VSA_COFF_WINDING), 1000); }, VSA_TABLE_ERR_WINDING);
        add("winding INT_MIN", [C](auto &b) { u32(b, C(VSA_COFF_WINDING), 0x80000000u); }, VSA_TABLE_ERR_WINDING);
        add("pos_scale 0", [C](auto &b) { f64(b, C(VSA_COFF_POS_SCALE), 0.0); }, VSA_TABLE_ERR_SCALE);
        add("pos_scale -1e-9", [C](auto &b) { f64(b, C(VSA_COFF_POS_SCALE), -1e-9); }, VSA_TABLE_ERR_SCALE);
        add("pos_scale 1 rad", [C](auto &b) { f64(b, C(VSA_COFF_POS_SCALE), 1.0); }, VSA_TABLE_ERR_SCALE);
        add("pos_scale NaN", [C](auto &b) { f64(b, C(VSA_COFF_POS_SCALE), kNaN); }, VSA_TABLE_ERR_SCALE);
        add("slope_scale inf", [C](auto &b) { f64(b, C(VSA_COFF_SLOPE_SCALE), kInf); }, VSA_TABLE_ERR_SCALE);
        add("slope_scale 0", [C](auto &b) { f64(b, C(VSA_COFF_SLOPE_SCALE), 0.0); }, VSA_TABLE_ERR_SCALE);
        add("pos_min NaN", [C](auto &b) { f64(b, C(VSA_COFF_POS_MIN), kNaN); }, VSA_TABLE_ERR_LIMITS);
        add("pos_min -1e300", [C](auto &b) { f64(b, C(VSA_COFF_POS_MIN), -1e300); }, VSA_TABLE_ERR_LIMITS);
        add("pos_max inf", [C](auto &b) { f64(b, C(VSA_COFF_POS_MAX), kInf); }, VSA_TABLE_ERR_LIMITS);
        add("pos_max < pos_min", [C](auto &b) { f64(b, C(VSA_COFF_POS_MAX), -5.0); }, VSA_TABLE_ERR_LIMITS);
        add("max_slope NaN", [C](auto &b) { f64(b, C(VSA_COFF_MAX_SLOPE), kNaN); }, VSA_TABLE_ERR_SPEED);
        add("max_slope -1", [C](auto &b) { f64(b, C(VSA_COFF_MAX_SLOPE), -1.0); }, VSA_TABLE_ERR_SPEED);
        add("max_slope 1e300", [C](auto &b) { f64(b, C(VSA_COFF_MAX_SLOPE), 1e300); }, VSA_TABLE_ERR_SPEED);
        add("max_error NaN", [C](auto &b) { f64(b, C(VSA_COFF_MAX_ERROR), kNaN); }, VSA_TABLE_ERR_SPEED);
        add("max_slope below the knots'",
            [C](auto &b) { f64(b, C(VSA_COFF_MAX_SLOPE), 0.9 * vsa_le_f64(b.data() + C(VSA_COFF_MAX_SLOPE))); },
            VSA_TABLE_ERR_KNOT_SLOPE);
        add("limits exclude the path",
            [C](auto &b) { f64(b, C(VSA_COFF_POS_MAX), vsa_le_f64(b.data() + C(VSA_COFF_POS_MIN)) + 0.01); },
            VSA_TABLE_ERR_KNOT_POSITION);
        add("knot position absurd",
            [knots, c, C](auto &b) {
                // INT32_MAX, with the upper limit pulled just below it when the
                // whole int32 range would fit inside the limits
                double top = 0.999 * 2147483647.0 * vsa_le_f64(b.data() + C(VSA_COFF_POS_SCALE));
                if (vsa_le_f64(b.data() + C(VSA_COFF_POS_MAX)) > top) f64(b, C(VSA_COFF_POS_MAX), top);
                u32(b, knots + 4 * c, 0x7FFFFFFFu);
            },
            VSA_TABLE_ERR_KNOT_POSITION);
        add("knot slope absurd", [knots, c](auto &b) { u32(b, knots + 4 * (6 + c), 0x80000000u); },
            VSA_TABLE_ERR_KNOT_SLOPE);
    }
    return m;
}

}  // namespace

TEST(Corrupt, AbsurdFieldValuesGiveTheSpecificCode)
{
    for (char which : {'A', 'B'}) {
        const std::vector<uint8_t> &good = valid(which);
        int checked = 0;
        for (const Mutation &mu : mutations(good)) {
            std::vector<uint8_t> t = good;
            mu.apply(t);
            fix_crc(t);  // the CRC is right: the field check itself must catch it
            vsa_table_diag dg;
            vsa_table_status s = open_(t, &dg);
            EXPECT_EQ(s, mu.expect) << "table " << which << ": " << mu.what << " gave " << vsa_table_status_name(s)
                                    << " (" << vsa_table_strerror(s) << ")";
            EXPECT_EQ(dg.status, s);
            checked++;
        }
        EXPECT_GT(checked, 150);
    }
    // a winding joint must move at least 2 pi |k| per unit phase somewhere
    std::vector<uint8_t> t = valid('B');
    ASSERT_EQ(vsa_le32s(t.data() + ch(0, VSA_COFF_WINDING)), 1);
    f64(t, ch(0, VSA_COFF_MAX_SLOPE), 6.0);
    fix_crc(t);
    EXPECT_EQ(open_(t), VSA_TABLE_ERR_SPEED);
}
