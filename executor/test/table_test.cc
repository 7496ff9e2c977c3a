// table_test.cc -- writer -> reader round trip (against the analytic path, as
// the executor evaluates the table), interpolation properties (C1 across the
// wrap, exact at knots, bounded lookup), sizes of format version 2, CRC.
// Spec: SYSTEM.md "Lookup table"; executor/TABLE_FORMAT.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "test_paths.h"
#include "vsa_crc32.h"

using namespace vsatest;

TEST(Crc32, CheckValueAndIncremental)
{
    EXPECT_EQ(vsa_crc32("123456789", 9), 0xCBF43926u);
    EXPECT_EQ(vsa_crc32("", 0), 0u);
    uint32_t c = vsa_crc32_update(0, "1234", 4);
    EXPECT_EQ(vsa_crc32_update(c, "56789", 5), 0xCBF43926u);
}

class RoundTrip : public ::testing::TestWithParam<char> {};

TEST_P(RoundTrip, ErrorBoundOnDenseGridAgainstTheTruePath)
{
    const char which = GetParam();
    for (double tol : {1e-3, 1e-4, 2e-5}) {
        vsa_writer_report rep;
        std::vector<uint8_t> t = build_table(which, tol, &rep);
        ASSERT_FALSE(t.empty()) << rep.message;
        vsa_table tab;
        vsa_table_diag dg;
        ASSERT_EQ(vsa_table_open(&tab, t.data(), t.size(), &dg), VSA_TABLE_OK) << vsa_table_strerror(dg.status);
        EXPECT_EQ(rep.size_bytes, t.size());
        EXPECT_EQ(tab.knot_count, rep.knot_count);
        EXPECT_LT(rep.knot_count, 2000u) << "adaptive knots should be far fewer than the input rows";
        EXPECT_EQ(tab.tolerance, float(tol));
        EXPECT_EQ(rep.size_bytes, VSA_TABLE_FILE_SIZE(rep.knot_count));
        for (int c = 0; c < 6; c++) {
            EXPECT_EQ(tab.ch[c].winding, path_winding(which, c));
            EXPECT_LE(rep.max_error[c], tol);
            EXPECT_LE(tab.ch[c].max_error, tol);
        }
        // Independent check against the analytic path on a grid that is neither
        // the input rows nor the writer's measurement grid, of what the executor
        // commands (the cursor, in counts). The writer's reference is a spline
        // through 2001 rows, itself ~1e-11 from the truth.
        double worst[6] = {0};
        const int N = 200003;
        vsa_interp_cursor cur;
        ASSERT_EQ(vsa_interp_init(&cur, &tab, 0), VSA_INTERP_OK);
        for (int i = 0; i < N; i++) {
            double u = (i + 0.318) / N, p[6], dp[6];
            int32_t q[6];
            vsa_interp_eval(&cur, vsa_ref_phase_from_double(u), q, nullptr);
            path_eval(which, u, p, dp);
            for (int c = 0; c < 6; c++) worst[c] = std::max(worst[c], std::fabs(vsa_pos_to_rad(q[c]) - p[c]));
        }
        for (int c = 0; c < 6; c++) {
            EXPECT_LE(worst[c], tol * 1.001 + 1e-9) << "channel " << c << " tol " << tol;
            // the writer's own measurement must agree with ours (not be optimistic)
            EXPECT_GE(rep.max_error[c] * 1.5 + 1e-9, worst[c]) << "channel " << c;
        }
        std::printf("  path %c tol %.0e: %u knots, %zu bytes, max error %.3g %.3g %.3g %.3g %.3g %.3g rad\n", which,
                    tol, rep.knot_count, rep.size_bytes, worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]);
    }
}

TEST_P(RoundTrip, C1AcrossTheWrapAndExactAtKnots)
{
    const char which = GetParam();
    std::vector<uint8_t> t = build_table(which);
    ASSERT_FALSE(t.empty());
    vsa_table tab;
    ASSERT_EQ(vsa_table_open(&tab, t.data(), t.size(), nullptr), VSA_TABLE_OK);
    double p0[6], d0[6];
    vsa_ref_eval_q64(&tab, 0, p0, d0);
    for (uint64_t back : {uint64_t(1) << 20, uint64_t(1) << 30, uint64_t(1) << 40}) {
        double p1[6], d1[6];
        vsa_ref_eval_q64(&tab, 0 - back, p1, d1);  // just before the wrap
        double eps = double(back) / 18446744073709551616.0;
        for (int c = 0; c < 6; c++) {
            double closing = p0[c] + kTwoPi * tab.ch[c].winding;
            // position: continuous, difference ~ slope * eps
            EXPECT_NEAR(p1[c] + d0[c] * eps, closing, 1e-9 + 50 * eps * eps) << c;
            // speed: continuous, difference ~ second derivative * eps
            EXPECT_NEAR(d1[c], d0[c], 1e-7 + 1e4 * eps) << c;
        }
    }
    // At every knot: value and slope equal the stored ones exactly, and the
    // derivative is continuous from both sides.
    for (uint32_t i = 0; i < tab.knot_count; i++) {
        uint64_t q = uint64_t(vsa_table_knot_phase(&tab, i)) << 32;
        double p[6], d[6], pl[6], dl[6];
        vsa_ref_eval_q64(&tab, q, p, d);
        vsa_ref_eval_q64(&tab, q - 1024, pl, dl);
        for (int c = 0; c < 6; c++) {
            double kp, km;
            vsa_ref_knot(&tab, i, c, &kp, &km);
            EXPECT_EQ(p[c], kp) << "knot " << i << " channel " << c;
            EXPECT_NEAR(d[c], km, 1e-9 * (1 + std::fabs(km)));
            double wrap = (i == 0) ? kTwoPi * tab.ch[c].winding : 0.0;
            EXPECT_NEAR(dl[c], km, 1e-6) << "left derivative at knot " << i;
            EXPECT_NEAR(pl[c], kp + wrap, 1e-6);
        }
    }
}

TEST_P(RoundTrip, SegmentLookupMatchesLinearScanAndIsBounded)
{
    std::vector<uint8_t> t = build_table(GetParam() == 'A' ? 'C' : 'B', 1e-5);  // 'C': ~400 knots, several per cell
    ASSERT_FALSE(t.empty());
    vsa_table tab;
    ASSERT_EQ(vsa_table_open(&tab, t.data(), t.size(), nullptr), VSA_TABLE_OK);
    std::mt19937_64 rng(42);
    for (int k = 0; k < 20000; k++) {
        uint32_t ph = uint32_t(rng());
        if (k < (int)tab.knot_count) ph = vsa_table_knot_phase(&tab, k);  // exactly at knots too
        uint32_t lin = 0;
        for (uint32_t i = 0; i < tab.knot_count; i++)
            if (vsa_table_knot_phase(&tab, i) <= ph) lin = i;
        ASSERT_EQ(vsa_interp_segment(&tab, ph), lin);
    }
}

TEST_P(RoundTrip, MaxSlopeBoundsTheInterpolantAndHeaderFields)
{
    const char which = GetParam();
    std::vector<uint8_t> t = build_table(which);
    vsa_table tab;
    ASSERT_EQ(vsa_table_open(&tab, t.data(), t.size(), nullptr), VSA_TABLE_OK);
    // max |dphi/du| in counts per unit phase bounds the exact interpolant and
    // the cursor's binary32 slope, and is tight
    double seen[6] = {0}, seen_f[6] = {0};
    vsa_interp_cursor cur;
    vsa_interp_init(&cur, &tab, 0);
    for (int i = 0; i < 100000; i++) {
        double p[6], d[6];
        float m[6];
        vsa_ref_eval(&tab, i / 100000.0, p, d);
        vsa_interp_eval(&cur, vsa_ref_phase_from_double(i / 100000.0), nullptr, m);
        for (int c = 0; c < 6; c++) {
            seen[c] = std::max(seen[c], std::fabs(d[c]) * VSA_COUNTS_PER_RAD);
            seen_f[c] = std::max(seen_f[c], double(std::fabs(m[c])));
        }
    }
    for (int c = 0; c < 6; c++) {
        EXPECT_LE(seen[c], tab.ch[c].max_slope);
        EXPECT_LE(seen_f[c], tab.ch[c].max_slope * (1 + 1e-6));
        EXPECT_GE(seen[c], tab.ch[c].max_slope * 0.999);  // and it is tight
        EXPECT_NEAR(tab.ch[c].max_abs_slope, tab.ch[c].max_slope * VSA_RAD_PER_COUNT, 1e-12);  // the double view
        EXPECT_LE(tab.ch[c].slope_shift, 8u) << "slopes of rad per unit phase fit int16 with a small shift";
    }
    EXPECT_EQ(tab.task_hash, which == 'A' ? 0x1111222233334444ull : 0x5555666677778888ull);
    EXPECT_DOUBLE_EQ(tab.cost, which == 'A' ? 1.25 : 2.5);
}

INSTANTIATE_TEST_SUITE_P(Paths, RoundTrip, ::testing::Values('A', 'B'));

TEST(Writer, RefusesBadInput)
{
    Samples s = path_samples('A', 101);
    vsa_writer_params p;
    vsa_writer_params_default(&p);
    uint8_t *buf;
    size_t len;
    vsa_writer_report rep;
    // not periodic
    std::vector<double> phi = s.phi;
    phi[100 * 6 + 1] += 0.01;
    EXPECT_EQ(vsa_table_build(s.u.data(), phi.data(), s.n, &p, &buf, &len, &rep), VSA_WRITER_ERR_NOT_PERIODIC);
    EXPECT_NE(std::strstr(rep.message, "phi2"), nullptr) << rep.message;
    // NaN
    phi = s.phi;
    phi[50 * 6 + 4] = NAN;
    EXPECT_EQ(vsa_table_build(s.u.data(), phi.data(), s.n, &p, &buf, &len, &rep), VSA_WRITER_ERR_NONFINITE);
    // phases not increasing
    std::vector<double> u = s.u;
    u[10] = u[9];
    EXPECT_EQ(vsa_table_build(u.data(), s.phi.data(), s.n, &p, &buf, &len, &rep), VSA_WRITER_ERR_ROWS);
    // outside limits
    p.pos_max[0] = 0.5;
    EXPECT_EQ(vsa_table_build(s.u.data(), s.phi.data(), s.n, &p, &buf, &len, &rep), VSA_WRITER_ERR_LIMITS);
    vsa_writer_params_default(&p);
    // too few knots allowed
    p.max_knots = 4;
    EXPECT_EQ(vsa_table_build(s.u.data(), s.phi.data(), s.n, &p, &buf, &len, &rep), VSA_WRITER_ERR_TOLERANCE);
    EXPECT_EQ(buf, nullptr);
    // a tolerance below one count: no table in counts can meet it
    vsa_writer_params_default(&p);
    p.tolerance = 1e-8;
    EXPECT_EQ(vsa_table_build(s.u.data(), s.phi.data(), s.n, &p, &buf, &len, &rep), VSA_WRITER_ERR_ARG);
    EXPECT_NE(std::strstr(rep.message, "one count"), nullptr) << rep.message;
    // too few rows
    vsa_writer_params_default(&p);
    EXPECT_EQ(vsa_table_build(s.u.data(), s.phi.data(), 5, &p, &buf, &len, &rep), VSA_WRITER_ERR_ARG);
}

TEST(Writer, PathRestingOnALimitIsWrittenInsideIt)
{
    // An optimal path lies on a limit for a stretch (a VSA actuator at its minimum
    // compliance): the reference spline and the interpolant overshoot where it
    // leaves the limit (the planner's gamma = 2 path with qp1 in [0, 1.2] did). Knots stay inside the limit, the interpolant
    // within the tolerance of it, and the reader accepts the table.
    const size_t n = 401;
    std::vector<double> u(n), phi(n * 6);
    for (size_t r = 0; r < n; r++) {
        u[r] = double(r) / (n - 1);
        for (int c = 0; c < 6; c++) phi[r * 6 + c] = 0.5 + 0.3 * std::sin(2 * M_PI * (u[r] + 0.1 * c));
        // on its lower limit 0 half the cycle, meeting it tangentially (C1), as an
        // optimum does where a constraint becomes active
        const double sn = std::max(0.0, std::sin(2 * M_PI * u[r]));
        phi[r * 6 + 4] = sn * sn;
    }
    vsa_writer_params p;
    vsa_writer_params_default(&p);
    p.pos_min[4] = 0.0;
    p.pos_max[4] = 1.0;
    uint8_t *buf = nullptr;
    size_t len = 0;
    vsa_writer_report rep;
    ASSERT_EQ(vsa_table_build(u.data(), phi.data(), n, &p, &buf, &len, &rep), VSA_WRITER_OK) << rep.message;
    vsa_table t;
    ASSERT_EQ(vsa_table_open(&t, buf, len, nullptr), VSA_TABLE_OK);
    double lo = 1, hi = 0, pp[6];
    for (int k = 0; k < 20000; k++) {
        vsa_ref_eval(&t, k / 20000.0, pp, nullptr);
        lo = std::min(lo, pp[4]);
        hi = std::max(hi, pp[4]);
    }
    EXPECT_GE(lo, -p.tolerance);
    EXPECT_LE(hi, 1.0 + p.tolerance);
    EXPECT_LE(rep.max_error[4], p.tolerance);
    vsa_writer_free(buf);
    // beyond the limit by more than the tolerance: refused
    phi[100 * 6 + 4] = -3 * p.tolerance;
    EXPECT_EQ(vsa_table_build(u.data(), phi.data(), n, &p, &buf, &len, &rep), VSA_WRITER_ERR_LIMITS);
}

TEST(Writer, CrankLikeTableFitsOneKibibyteWithItsBudget)
{
    // path B turns two joints like the crank tasks: its table is the size the
    // reference tables have (24-26 knots); format v2 stores 26 bytes per knot
    vsa_writer_report rep;
    std::vector<uint8_t> t = build_table('B', 1e-4, &rep);
    ASSERT_FALSE(t.empty()) << rep.message;
    EXPECT_LE(t.size(), 1024u);
    EXPECT_EQ(t.size(), 196u + 26u * rep.knot_count + 24u * ((rep.knot_count + 31u) / 32u));
    for (int c = 0; c < 6; c++) {
        // quantisation, binary32 evaluation and rounding (vsa_interp.c): at least
        // the two half counts, and a small part of the tolerance
        EXPECT_GE(rep.budget[c], VSA_RAD_PER_COUNT);
        EXPECT_LE(rep.budget[c], 0.15e-4) << c;
        EXPECT_EQ(rep.pos_resolution[c], VSA_RAD_PER_COUNT);
    }
    std::printf("  path B: %zu bytes, %u knots, budget %.3g rad\n", t.size(), rep.knot_count, rep.budget[0]);
}

TEST(Writer, ResidualBeyondInt16SplitsTheSegment)
{
    // A fast channel (0.8 rad amplitude at 7 cycles per cycle) at a loose
    // tolerance: long segments whose position departs from the trapezoid
    // prediction by more than 32767 counts. The writer splits them; the table
    // still meets the tolerance as the executor evaluates it.
    const size_t n = 2001;
    std::vector<double> u(n), phi(n * 6);
    for (size_t r = 0; r < n; r++) {
        u[r] = double(r) / (n - 1);
        double p[6], d[6];
        path_eval('A', u[r], p, d);
        for (int c = 0; c < 6; c++) phi[r * 6 + c] = p[c];
        phi[r * 6 + 1] = 0.8 * std::sin(2 * M_PI * 7 * u[r]);
    }
    vsa_writer_params p;
    vsa_writer_params_default(&p);
    p.tolerance = 0.05;
    uint8_t *buf = nullptr;
    size_t len = 0;
    vsa_writer_report rep;
    ASSERT_EQ(vsa_table_build(u.data(), phi.data(), n, &p, &buf, &len, &rep), VSA_WRITER_OK) << rep.message;
    EXPECT_GT(rep.residual_splits, 0u);
    vsa_table t;
    ASSERT_EQ(vsa_table_open(&t, buf, len, nullptr), VSA_TABLE_OK);
    double worst = 0;
    for (int i = 0; i < 20000; i++) {
        double uu = (i + 0.5) / 20000;
        int32_t q[6];
        vsa_interp_eval_at(&t, vsa_ref_phase_from_double(uu), q, nullptr);
        worst = std::max(worst, std::fabs(vsa_pos_to_rad(q[1]) - 0.8 * std::sin(2 * M_PI * 7 * uu)));
    }
    EXPECT_LE(worst, p.tolerance);
    vsa_writer_free(buf);
}

TEST(Writer, FewerKnotsForLooserTolerance)
{
    vsa_writer_report r3, r4, r5;
    ASSERT_FALSE(build_table('B', 1e-3, &r3).empty());
    ASSERT_FALSE(build_table('B', 1e-4, &r4).empty());
    ASSERT_FALSE(build_table('B', 2e-5, &r5).empty());
    EXPECT_LT(r3.knot_count, r4.knot_count);
    EXPECT_LT(r4.knot_count, r5.knot_count);
}

TEST(Hash, Fnv1a64KnownValues)
{
    EXPECT_EQ(vsa_fnv1a64("", 0), 0xcbf29ce484222325ull);
    EXPECT_EQ(vsa_fnv1a64("a", 1), 0xaf63dc4c8601ec8cull);
    EXPECT_EQ(vsa_fnv1a64("foobar", 6), 0x85944171f73967e8ull);
}

TEST(Writer, NonUniformRowsAndFileOutput)
{
    // rows need not be uniform: jittered phases, same error bound
    std::mt19937_64 rng(3);
    const size_t n = 1500;
    std::vector<double> u(n), phi(n * 6);
    for (size_t r = 0; r < n; r++) {
        u[r] = (r == 0) ? 0.0 : (r + 1 == n ? 1.0 : (r + 0.4 * (double(rng() % 1000) / 1000.0 - 0.5)) / (n - 1));
        double p[6], d[6];
        path_eval('B', u[r], p, d);
        for (int c = 0; c < 6; c++) phi[r * 6 + c] = p[c];
    }
    vsa_writer_params par;
    vsa_writer_params_default(&par);
    vsa_writer_report rep;
    std::string path = ::testing::TempDir() + "vsa_writer_test.bin";
    ASSERT_EQ(vsa_table_build_file(u.data(), phi.data(), n, &par, path.c_str(), &rep), VSA_WRITER_OK) << rep.message;
    FILE *f = std::fopen(path.c_str(), "rb");
    ASSERT_NE(f, nullptr);
    std::vector<uint8_t> buf(rep.size_bytes + 1);
    size_t got = std::fread(buf.data(), 1, buf.size(), f);
    std::fclose(f);
    std::remove(path.c_str());
    ASSERT_EQ(got, rep.size_bytes);
    vsa_table t;
    ASSERT_EQ(vsa_table_open(&t, buf.data(), got, nullptr), VSA_TABLE_OK);
    double worst = 0;
    for (int i = 0; i < 50000; i++) {
        double uu = (i + 0.77) / 50000, p[6], d[6], q[6];
        path_eval('B', uu, p, d);
        vsa_ref_eval(&t, uu, q, nullptr);
        for (int c = 0; c < 6; c++) worst = std::max(worst, std::fabs(q[c] - p[c]));
    }
    EXPECT_LE(worst, 1.001e-4);
    // the unwritable path: an I/O error with the reason
    EXPECT_EQ(vsa_table_build_file(u.data(), phi.data(), n, &par, "/nonexistent/dir/t.bin", &rep), VSA_WRITER_ERR_IO);
    EXPECT_NE(std::strstr(rep.message, "/nonexistent/dir/t.bin"), nullptr);
}

TEST(PathCsv, ReadsThePlannersFormatAndRefusesOthers)
{
    std::string path = ::testing::TempDir() + "vsa_path_test.csv";
    auto write = [&](const std::string &text) {
        FILE *f = std::fopen(path.c_str(), "w");
        std::fputs(text.c_str(), f);
        std::fclose(f);
    };
    vsa_path p;
    char err[256];
    write(std::string(VSA_PATH_CSV_HEADER) + "\r\n0,1,2,3,4,5,6,7,8,9,10,11,12\n1,1,2,3,4,5,6,7,8,9,10,11,12.5\n");
    ASSERT_EQ(vsa_path_csv_read(path.c_str(), &p, err, sizeof err), VSA_WRITER_OK) << err;
    EXPECT_EQ(p.n, 2u);
    EXPECT_EQ(p.t[1], 1.0);
    EXPECT_EQ(p.q[5], 6.0);
    EXPECT_EQ(p.phi[6 + 5], 12.5);
    vsa_path_free(&p);
    write("t,phi1\n0,1\n");
    EXPECT_EQ(vsa_path_csv_read(path.c_str(), &p, err, sizeof err), VSA_WRITER_ERR_FORMAT);
    write(std::string(VSA_PATH_CSV_HEADER) + "\n0,1,2,3,4,5,6,7,8,9,10,11\n");
    EXPECT_EQ(vsa_path_csv_read(path.c_str(), &p, err, sizeof err), VSA_WRITER_ERR_FORMAT);
    EXPECT_NE(std::strstr(err, ":2:"), nullptr) << err;
    write(std::string(VSA_PATH_CSV_HEADER) + "\n0,1,2,3,4,5,6,7,8,9,10,11,nan\n");
    EXPECT_EQ(vsa_path_csv_read(path.c_str(), &p, err, sizeof err), VSA_WRITER_ERR_NONFINITE);
    write(std::string(VSA_PATH_CSV_HEADER) + "\n0,1,2,3,4,5,6,7,8,9,10,11,12,13\n");
    EXPECT_EQ(vsa_path_csv_read(path.c_str(), &p, err, sizeof err), VSA_WRITER_ERR_FORMAT);
    std::remove(path.c_str());
    EXPECT_EQ(vsa_path_csv_read(path.c_str(), &p, err, sizeof err), VSA_WRITER_ERR_IO);
    uint64_t h;
    EXPECT_EQ(vsa_hash_file(path.c_str(), &h), -1);
}
