// corrupt_test.cc -- the reader refuses every single-bit flip, every truncation
// and every header field set to an absurd value, each with the right code.
// Spec: SYSTEM.md "Lookup table" (bad tables are refused, nothing runs);
// the codes of executor/TABLE_FORMAT.md "Order of checks".
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <cstdio>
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
    vsa_table_put_le32(t.data() + t.size() - 4, vsa_crc32(t.data(), t.size() - 4));
}

bool is_structural(vsa_table_status s)
{
    return s == VSA_TABLE_ERR_MAGIC || s == VSA_TABLE_ERR_VERSION || s == VSA_TABLE_ERR_OLD_VERSION ||
           s == VSA_TABLE_ERR_HEADER_SIZE || s == VSA_TABLE_ERR_CHANNEL_COUNT || s == VSA_TABLE_ERR_INTERP_KIND ||
           s == VSA_TABLE_ERR_KNOT_COUNT || s == VSA_TABLE_ERR_FILE_SIZE || s == VSA_TABLE_ERR_TRUNCATED ||
           s == VSA_TABLE_ERR_TRAILING;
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
                if (byte < VSA_TOFF_TASK_HASH) {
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
const float kNaNf = std::numeric_limits<float>::quiet_NaN();
const float kInff = std::numeric_limits<float>::infinity();

void f64(std::vector<uint8_t> &t, size_t off, double v) { vsa_table_put_le_f64(t.data() + off, v); }
void f32(std::vector<uint8_t> &t, size_t off, float v) { vsa_table_put_le_f32(t.data() + off, v); }
void u32(std::vector<uint8_t> &t, size_t off, uint32_t v) { vsa_table_put_le32(t.data() + off, v); }
void u16(std::vector<uint8_t> &t, size_t off, uint16_t v) { vsa_table_put_le16(t.data() + off, v); }
size_t ch(int c, size_t field) { return VSA_TABLE_FILE_HEADER_SIZE + c * VSA_TABLE_CHANNEL_DESC_SIZE + field; }

std::vector<Mutation> mutations(const std::vector<uint8_t> &t)
{
    const uint32_t n = vsa_table_le32(t.data() + VSA_TOFF_KNOT_COUNT);
    const size_t phases = VSA_TABLE_PHASES_OFFSET, cps = VSA_TABLE_CHECKPOINTS_OFFSET(n),
                 knots = VSA_TABLE_KNOTS_OFFSET(n);
    std::vector<Mutation> m = {
        {"magic", [](auto &b) { b[3] = 'X'; }, VSA_TABLE_ERR_MAGIC},
        {"version 0", [](auto &b) { u16(b, VSA_TOFF_VERSION, 0); }, VSA_TABLE_ERR_VERSION},
        {"version 1", [](auto &b) { u16(b, VSA_TOFF_VERSION, 1); }, VSA_TABLE_ERR_OLD_VERSION},
        {"version 3", [](auto &b) { u16(b, VSA_TOFF_VERSION, 3); }, VSA_TABLE_ERR_VERSION},
        {"version 65535", [](auto &b) { u16(b, VSA_TOFF_VERSION, 65535); }, VSA_TABLE_ERR_VERSION},
        {"header_size 0", [](auto &b) { u16(b, VSA_TOFF_HEADER_SIZE, 0); }, VSA_TABLE_ERR_HEADER_SIZE},
        {"header_size 448 (v1)", [](auto &b) { u16(b, VSA_TOFF_HEADER_SIZE, 448); }, VSA_TABLE_ERR_HEADER_SIZE},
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
        {"cost NaN", [](auto &b) { f64(b, VSA_TOFF_COST, kNaN); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"cost -inf", [](auto &b) { f64(b, VSA_TOFF_COST, -kInf); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"cost -1e301", [](auto &b) { f64(b, VSA_TOFF_COST, -1e301); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance 0", [](auto &b) { f32(b, VSA_TOFF_TOLERANCE, 0.0f); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance -1", [](auto &b) { f32(b, VSA_TOFF_TOLERANCE, -1.0f); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance 2", [](auto &b) { f32(b, VSA_TOFF_TOLERANCE, 2.0f); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance NaN", [](auto &b) { f32(b, VSA_TOFF_TOLERANCE, kNaNf); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"tolerance inf", [](auto &b) { f32(b, VSA_TOFF_TOLERANCE, kInff); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"max_error NaN", [](auto &b) { f32(b, VSA_TOFF_MAX_ERROR, kNaNf); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"max_error -1", [](auto &b) { f32(b, VSA_TOFF_MAX_ERROR, -1.0f); }, VSA_TABLE_ERR_HEADER_VALUE},
        {"knot phase 0 not zero", [phases](auto &b) { u16(b, phases, 1); }, VSA_TABLE_ERR_KNOT_PHASE},
        {"knot phases equal", [phases](auto &b) { u16(b, phases + 4, vsa_table_le16(b.data() + phases + 2)); },
         VSA_TABLE_ERR_KNOT_PHASE},
        {"knot phases decreasing",
         [phases, n](auto &b) { u16(b, phases + 2 * (n - 1), uint16_t(vsa_table_le16(b.data() + phases + 2 * (n - 2)) - 1)); },
         VSA_TABLE_ERR_KNOT_PHASE},
    };
    for (int c = 0; c < 6; c++) {
        auto C = [c](size_t f) { return ch(c, f); };
        std::string s = "channel " + std::to_string(c) + " ";
        auto add = [&](const std::string &w, std::function<void(std::vector<uint8_t> &)> f, vsa_table_status e) {
            m.push_back({s + w, f, e});
        };
        add("kind 0", [C](auto &b) { b[C(VSA_COFF_KIND)] = 0; }, VSA_TABLE_ERR_CHANNEL_META);
        add("kind 255", [C](auto &b) { b[C(VSA_COFF_KIND)] = 255; }, VSA_TABLE_ERR_CHANNEL_META);
        add("unit 1 (rad, v1)", [C](auto &b) { b[C(VSA_COFF_UNIT)] = 1; }, VSA_TABLE_ERR_CHANNEL_META);
        add("joint 0", [C](auto &b) { b[C(VSA_COFF_JOINT)] = 0; }, VSA_TABLE_ERR_CHANNEL_META);
        add("joint 9", [C](auto &b) { b[C(VSA_COFF_JOINT)] = 9; }, VSA_TABLE_ERR_CHANNEL_META);
        add("slope shift 17", [C](auto &b) { b[C(VSA_COFF_SLOPE_SHIFT)] = 17; }, VSA_TABLE_ERR_SCALE);
        add("slope shift 255", [C](auto &b) { b[C(VSA_COFF_SLOPE_SHIFT)] = 255; }, VSA_TABLE_ERR_SCALE);
        add("reserved", [C](auto &b) { u16(b, C(VSA_COFF_RESERVED), 1); }, VSA_TABLE_ERR_RESERVED);
        add("winding +1000", [C](auto &b) { u16(b, C(VSA_COFF_WINDING), 1000); }, VSA_TABLE_ERR_WINDING);
        add("winding -32768", [C](auto &b) { u16(b, C(VSA_COFF_WINDING), 0x8000u); }, VSA_TABLE_ERR_WINDING);
        add("pos_min INT32_MIN", [C](auto &b) { u32(b, C(VSA_COFF_POS_MIN), 0x80000000u); }, VSA_TABLE_ERR_LIMITS);
        add("pos_min 2^30 + 1", [C](auto &b) { u32(b, C(VSA_COFF_POS_MIN), 0x40000001u); }, VSA_TABLE_ERR_LIMITS);
        add("pos_max INT32_MAX", [C](auto &b) { u32(b, C(VSA_COFF_POS_MAX), 0x7FFFFFFFu); }, VSA_TABLE_ERR_LIMITS);
        add("pos_max = pos_min",
            [C](auto &b) { u32(b, C(VSA_COFF_POS_MAX), vsa_table_le32(b.data() + C(VSA_COFF_POS_MIN))); },
            VSA_TABLE_ERR_LIMITS);
        add("max_slope 2^30 + 1", [C](auto &b) { u32(b, C(VSA_COFF_MAX_SLOPE), 0x40000001u); }, VSA_TABLE_ERR_SPEED);
        add("max_slope 2^32 - 1", [C](auto &b) { u32(b, C(VSA_COFF_MAX_SLOPE), 0xFFFFFFFFu); }, VSA_TABLE_ERR_SPEED);
        add("max_error NaN", [C](auto &b) { f32(b, C(VSA_COFF_MAX_ERROR), kNaNf); }, VSA_TABLE_ERR_SPEED);
        add("max_error 2", [C](auto &b) { f32(b, C(VSA_COFF_MAX_ERROR), 2.0f); }, VSA_TABLE_ERR_SPEED);
        add("max_slope below the knots'",
            [C](auto &b) {
                u32(b, C(VSA_COFF_MAX_SLOPE), uint32_t(0.9 * vsa_table_le32(b.data() + C(VSA_COFF_MAX_SLOPE))));
            },
            VSA_TABLE_ERR_KNOT_SLOPE);
        add("slope shift 16 (every slope far beyond max_slope)", [C](auto &b) { b[C(VSA_COFF_SLOPE_SHIFT)] = 16; },
            VSA_TABLE_ERR_KNOT_SLOPE);
        add("limits exclude the path",
            [C](auto &b) { u32(b, C(VSA_COFF_POS_MAX), vsa_table_le32(b.data() + C(VSA_COFF_POS_MIN)) + 100); },
            VSA_TABLE_ERR_KNOT_POSITION);
        add("checkpoint 0 absurd", [cps, c](auto &b) { u32(b, cps + 4 * c, 0x7FFFFFFFu); },
            VSA_TABLE_ERR_KNOT_POSITION);
        add("residual of knot 1 off by one count",
            [knots, c](auto &b) {
                size_t o = knots + VSA_TABLE_KNOT_RECORD_SIZE + 2 * (6 + c);
                u16(b, o, uint16_t(vsa_table_le16(b.data() + o) + 1));
            },
            VSA_TABLE_ERR_KNOT_CHAIN);
        add("closing residual off by one count",
            [knots, c, n](auto &b) {
                size_t o = knots + VSA_TABLE_KNOT_RECORD_SIZE * (n - 1) + 2 * (6 + c);
                u16(b, o, uint16_t(vsa_table_le16(b.data() + o) - 1));
            },
            VSA_TABLE_ERR_KNOT_CHAIN);
        if (n > VSA_TABLE_CHECKPOINT_KNOTS)
            add("checkpoint 1 off by one count",
                [cps, c](auto &b) {
                    size_t o = cps + VSA_TABLE_CHECKPOINT_SIZE + 4 * c;
                    u32(b, o, vsa_table_le32(b.data() + o) + 1);
                },
                VSA_TABLE_ERR_KNOT_CHAIN);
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
    // a winding joint must move at least k turns per unit phase somewhere
    std::vector<uint8_t> t = valid('B');
    ASSERT_EQ(vsa_table_le16s(t.data() + ch(0, VSA_COFF_WINDING)), 1);
    u32(t, ch(0, VSA_COFF_MAX_SLOPE), VSA_POS_PER_TURN - 1);
    fix_crc(t);
    EXPECT_EQ(open_(t), VSA_TABLE_ERR_SPEED);
}

TEST(Corrupt, VersionOneTableIsRefusedWithTheWayOut)
{
    // executor/test/data/table_v1.bin: a format version 1 table (path B, 13 knots,
    // written by vsatable before format version 2). It must never be read as v2.
    FILE *f = std::fopen(VSA_TEST_DATA "/table_v1.bin", "rb");
    ASSERT_NE(f, nullptr) << VSA_TEST_DATA "/table_v1.bin";
    std::vector<uint8_t> t(4096);
    t.resize(std::fread(t.data(), 1, t.size(), f));
    std::fclose(f);
    ASSERT_EQ(t.size(), 1128u);
    ASSERT_EQ(vsa_table_le16(t.data() + VSA_TOFF_VERSION), 1u);
    vsa_table tab;
    vsa_table_diag dg;
    EXPECT_EQ(vsa_table_open(&tab, t.data(), t.size(), &dg), VSA_TABLE_ERR_OLD_VERSION);
    EXPECT_EQ(dg.offset, VSA_TOFF_VERSION);
    EXPECT_EQ(tab.knots, nullptr);
    EXPECT_NE(std::strstr(vsa_table_strerror(VSA_TABLE_ERR_OLD_VERSION), "re-plan"), nullptr);
    // even truncated to its first 10 bytes, it is the version that speaks
    EXPECT_EQ(vsa_table_open(&tab, t.data(), 10, &dg), VSA_TABLE_ERR_OLD_VERSION);
}

namespace {

// An independent writer of format version 2 from integer knot data, following
// TABLE_FORMAT.md (not the planner's writer), for tables the planner would
// never write. Residuals come from the documented rule; each must fit int16.
struct Craft {
    std::vector<uint16_t> u;                  // knot phases, Q0.16
    std::vector<std::array<int32_t, 6>> P;    // positions, counts
    std::vector<std::array<int16_t, 6>> s;    // stored slopes
    int shift[6] = {0}, k[6] = {0};
    int32_t lo[6], hi[6];
    uint32_t max_slope[6];
};

int64_t slope_of(const Craft &t, size_t i, int c) { return int64_t(t.k[c]) * 1048576 + int64_t(t.s[i][c]) * (int64_t(1) << t.shift[c]); }

std::vector<uint8_t> craft(const Craft &t)
{
    const uint32_t n = uint32_t(t.u.size()), ncp = (n + 31) / 32;
    const uint32_t size = 192 + 2 * n + 24 * ncp + 24 * n + 4;
    std::vector<uint8_t> b(size, 0);
    std::memcpy(b.data(), "VSATABLE", 8);
    u16(b, 8, 2), u16(b, 10, 192), u16(b, 12, 6), u16(b, 14, 1);
    u32(b, 16, n), u32(b, 20, size);
    f64(b, 32, 1.0), f32(b, 40, 1e-4f), f32(b, 44, 0.0f);
    for (int c = 0; c < 6; c++) {
        const size_t d = 48 + 24 * c;
        b[d] = c < 3 ? 1 : 2, b[d + 1] = 2, b[d + 2] = uint8_t(c % 3 + 1), b[d + 3] = uint8_t(t.shift[c]);
        u16(b, d + 4, uint16_t(int16_t(t.k[c])));
        u32(b, d + 8, uint32_t(t.lo[c])), u32(b, d + 12, uint32_t(t.hi[c])), u32(b, d + 16, t.max_slope[c]);
    }
    for (uint32_t i = 0; i < n; i++) u16(b, 192 + 2 * i, t.u[i]);
    for (uint32_t j = 0; j < ncp; j++)
        for (int c = 0; c < 6; c++) u32(b, 192 + 2 * n + 24 * j + 4 * c, uint32_t(t.P[32 * j][c]));
    const size_t rec = 192 + 2 * n + 24 * ncp;
    for (uint32_t i = 0; i < n; i++)
        for (int c = 0; c < 6; c++) {
            const int64_t h = int64_t(i + 1 < n ? t.u[i + 1] : 65536) - t.u[i];
            const int64_t m = slope_of(t, i, c) + slope_of(t, (i + 1) % n, c);
            const int64_t num = h * m + 65536, pred = num >= 0 ? num / 131072 : -((-num + 131071) / 131072);
            const int64_t next = (i + 1 < n) ? t.P[i + 1][c] : int64_t(t.P[0][c]) + int64_t(t.k[c]) * 1048576;
            const int64_t r = next - t.P[i][c] - pred;
            EXPECT_TRUE(r >= -32768 && r <= 32767) << "residual of knot " << i << " channel " << c << ": " << r;
            u16(b, rec + 24 * i + 2 * c, uint16_t(t.s[i][c]));
            u16(b, rec + 24 * i + 2 * (6 + c), uint16_t(int16_t(r)));
        }
    fix_crc(b);
    return b;
}

// Four knots a quarter cycle apart; channel 0 climbs by about 2^28 counts in
// the first quarter (slopes 2^30 counts per unit phase), stands, comes back.
Craft steep(int32_t r0)
{
    Craft t;
    t.u = {0, 16384, 32768, 49152};
    const int32_t P0 = -(1 << 29), P1 = P0 + (1 << 28) + r0;
    t.P = {{{P0, 0, 0, 0, 0, 0}}, {{P1, 0, 0, 0, 0, 0}}, {{P1, 0, 0, 0, 0, 0}}, {{P0 + r0 + 100, 0, 0, 0, 0, 0}}};
    t.s = {{{16384, 0, 0, 0, 0, 0}}, {{16384, 0, 0, 0, 0, 0}}, {{-16384, 0, 0, 0, 0, 0}}, {{-16384, 0, 0, 0, 0, 0}}};
    for (int c = 0; c < 6; c++) t.lo[c] = -(1 << 30), t.hi[c] = 1 << 30, t.max_slope[c] = 1u << 30;
    t.shift[0] = 16;
    return t;
}

}  // namespace

TEST(Corrupt, AnIndependentWriterOfTheDocumentedFormatIsRead)
{
    // eight knots of a sine in two channels, one of them winding: the layout and
    // the decoding rule of TABLE_FORMAT.md, written here from scratch
    Craft t;
    for (int i = 0; i < 40; i++) {  // 40 knots: two checkpoints
        t.u.push_back(uint16_t(i * 65536 / 40));
        std::array<int32_t, 6> p{};
        std::array<int16_t, 6> s{};
        const double w = 2 * M_PI * i / 40.0;
        p[1] = int32_t(std::lround(150000 * std::sin(w)));
        s[1] = int16_t(std::lround(150000 * 2 * M_PI * std::cos(w) / 32));  // shift 5
        p[0] = int32_t(std::lround(1048576.0 * i / 40 + 30000 * std::sin(w))) - 400000;
        s[0] = int16_t(std::lround(30000 * 2 * M_PI * std::cos(w) / 16));    // shift 4, winding 1
        t.P.push_back(p);
        t.s.push_back(s);
    }
    for (int c = 0; c < 6; c++) t.lo[c] = -2000000, t.hi[c] = 2000000, t.max_slope[c] = 1500000;
    t.shift[1] = 5, t.shift[0] = 4, t.k[0] = 1;
    std::vector<uint8_t> b = craft(t);
    vsa_table tab;
    vsa_table_diag dg;
    ASSERT_EQ(vsa_table_open(&tab, b.data(), b.size(), &dg), VSA_TABLE_OK) << vsa_table_status_name(dg.status);
    for (uint32_t i = 0; i < 40; i++) {
        int32_t P[6];
        vsa_table_positions(&tab, i, P);
        for (int c = 0; c < 6; c++) ASSERT_EQ(P[c], t.P[i][c]) << "knot " << i;
        EXPECT_EQ(vsa_table_slope(&tab, i, 0), slope_of(t, i, 0));
    }
}

TEST(Corrupt, ASegmentBeyondTheEvaluationsRangeIsRefused)
{
    // 2^28 - 100 counts in a segment: valid, and the cursor evaluates it within
    // its error budget; 2^28 + 100: ERR_SEGMENT
    std::vector<uint8_t> ok = craft(steep(-100)), bad = craft(steep(100));
    vsa_table t;
    vsa_table_diag dg;
    ASSERT_EQ(vsa_table_open(&t, ok.data(), ok.size(), &dg), VSA_TABLE_OK) << vsa_table_status_name(dg.status);
    vsa_interp_cursor cur;
    ASSERT_EQ(vsa_interp_init(&cur, &t, 0), VSA_INTERP_OK);
    for (int k = 0; k < 4000; k++) {
        const uint64_t q = uint64_t(k) * (UINT64_MAX / 4000);
        int32_t p[6];
        double r[6];
        vsa_interp_eval(&cur, q, p, nullptr);
        vsa_ref_eval_q64(&t, q, r, nullptr);
        const double exact = r[0] * VSA_COUNTS_PER_RAD;
        ASSERT_LE(std::fabs(p[0] - exact), vsa_ref_float_bound(&t, cur.seg, 0) + 0.5 + std::fabs(exact) * 1e-7) << k;
    }
    EXPECT_EQ(vsa_table_open(&t, bad.data(), bad.size(), &dg), VSA_TABLE_ERR_SEGMENT);
    EXPECT_EQ(dg.channel, 0);
    EXPECT_EQ(dg.knot, 0);
}
