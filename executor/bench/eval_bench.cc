// eval_bench.cc -- what evaluating the lookup table costs and what it saves,
// against the naive baseline: dense uniform tables with linear interpolation,
// float32 and float64, each as small as it can be while its error is no larger
// than the lookup table's. All three run side by side in one process,
// interleaved over many rounds; we report medians and ratios, the sizes and
// their ratios, and the executor's step cost. Spec: SYSTEM.md "Lookup table",
// "Executor"; the numeric profile in executor/core/vsa_interp.h.
//
// Paths: the synthetic paths A and B (executor/test/test_paths.h, exact), and
// the planner's reference tasks when given: `table_bench [NAME DIR]...` with
// DIR holding the planner's table.bin and path.csv (the path's rows, 2001 per
// cycle, interpolated by a local cubic through four rows: about 1e-9 rad from
// the planner's path, far below the tables' 1e-4 rad).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "test_paths.h"
#include "vsa_exec.h"

using namespace vsatest;
using Clock = std::chrono::steady_clock;

namespace {

// The path a table approximates: phi_c(u) in rad for u in [0,1).
using PathFn = std::function<void(double u, double p[6])>;

// Reference from the planner's path.csv: a local cubic (Lagrange) through the
// four rows around u, periodic with the winding's 2 pi k per cycle.
struct CsvPath {
    std::vector<double> u, phi;  // rows, 6 per row
    size_t n = 0;                // rows without the closing one
    int k[6] = {0};
    bool load(const std::string &file)
    {
        vsa_path p;
        char err[256];
        if (vsa_path_csv_read(file.c_str(), &p, err, sizeof err) != VSA_WRITER_OK) {
            std::fprintf(stderr, "bench: %s\n", err);
            return false;
        }
        n = p.n - 1;
        u.assign(p.t, p.t + p.n);
        phi.assign(p.phi, p.phi + p.n * 6);
        for (int c = 0; c < 6; c++) k[c] = int(std::lround((phi[n * 6 + c] - phi[c]) / kTwoPi));
        vsa_path_free(&p);
        return true;
    }
    // row r of the periodic extension
    double row(long r, int c, double *ur) const
    {
        long m = ((r % long(n)) + long(n)) % long(n), turns = (r - m) / long(n);
        *ur = u[size_t(m)] + double(turns);
        return phi[size_t(m) * 6 + c] + kTwoPi * k[c] * double(turns);
    }
    void eval(double x, double p[6]) const
    {
        long i = long(std::upper_bound(u.begin(), u.begin() + long(n) + 1, x) - u.begin()) - 1;
        for (int c = 0; c < 6; c++) {
            double xs[4], ys[4];
            for (int j = 0; j < 4; j++) ys[j] = row(i - 1 + j, c, &xs[j]);
            double s = 0;
            for (int j = 0; j < 4; j++) {
                double w = 1;
                for (int m = 0; m < 4; m++)
                    if (m != j) w *= (x - xs[m]) / (xs[j] - xs[m]);
                s += w * ys[j];
            }
            p[c] = s;
        }
    }
};

// Naive baseline: N+1 rows of 6 values (T = float or double) over u in [0,1],
// linear interpolation, the position and its slope per channel.
template <class T> struct Linear {
    size_t n = 0;
    std::vector<T> a;  // (n+1) x 6
    void build(const PathFn &path, size_t N)
    {
        n = N;
        a.resize((N + 1) * 6);
        for (size_t i = 0; i <= N; i++) {
            double p[6];
            path(double(i) / double(N), p);
            for (int c = 0; c < 6; c++) a[i * 6 + c] = T(p[c]);
        }
    }
    inline void eval(T u, T *pos, T *vel) const
    {
        T x = u * T(n);
        size_t i = size_t(x);
        if (i >= n) i = n - 1;
        T f = x - T(i);
        const T *r0 = &a[i * 6], *r1 = r0 + 6;
        for (int c = 0; c < 6; c++) {
            T d = r1[c] - r0[c];
            pos[c] = r0[c] + f * d;
            vel[c] = d * T(n);
        }
    }
    size_t bytes() const { return a.size() * sizeof(T); }
};

// Max |approximation - path| over all channels on a dense grid, rad.
double max_error(const PathFn &path, const std::function<void(double, double *)> &approx)
{
    double worst = 0;
    const int M = 200003;
    for (int i = 0; i < M; i++) {
        double u = (i + 0.5) / M, p[6], q[6];
        path(u, p);
        approx(u, q);
        for (int c = 0; c < 6; c++) worst = std::max(worst, std::fabs(q[c] - p[c]));
    }
    return worst;
}

// The smallest linear table whose error is at most `target` (error ~ 1/N^2:
// bracket, then bisect).
template <class T> Linear<T> equal_error(const PathFn &path, double target, double *err)
{
    Linear<T> L;
    auto e = [&](size_t N) {
        L.build(path, N);
        return max_error(path, [&L](double u, double *q) {
            T p[6], v[6];
            L.eval(T(u), p, v);
            for (int c = 0; c < 6; c++) q[c] = double(p[c]);
        });
    };
    size_t lo = 8, hi = 16;
    while (e(hi) > target) {
        lo = hi;
        hi *= 2;
        if (hi > (size_t(1) << 22)) break;  // a float32 table may never get there
    }
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (e(mid) <= target) hi = mid;
        else lo = mid;
    }
    *err = e(hi);
    return L;
}

volatile double g_sink;

template <class F> double time_ns_per_eval(F &&f, int evals)
{
    auto t0 = Clock::now();
    double s = f(evals);
    auto t1 = Clock::now();
    g_sink = s;
    return std::chrono::duration<double, std::nano>(t1 - t0).count() / evals;
}

double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}
double pct(std::vector<double> v, double p)
{
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, size_t(p * (v.size() - 1) + 0.5))];
}

struct Case {
    std::string name;
    std::vector<uint8_t> buf;
    PathFn path;
};

int bench_case(const Case &k)
{
    vsa_table t;
    vsa_table_diag dg;
    if (vsa_table_open(&t, k.buf.data(), k.buf.size(), &dg) != VSA_TABLE_OK) {
        std::fprintf(stderr, "bench: %s: table refused: %s\n", k.name.c_str(), vsa_table_strerror(dg.status));
        return 1;
    }
    // the table as the executor commands it (int32 counts)
    vsa_interp_cursor cur;
    vsa_interp_init(&cur, &t, 0);
    const double err_t = max_error(k.path, [&cur](double u, double *q) {
        int32_t p[6];
        vsa_interp_eval(&cur, vsa_ref_phase_from_double(u), p, nullptr);
        for (int c = 0; c < 6; c++) q[c] = vsa_pos_to_rad(p[c]);
    });
    double err64, err32;
    Linear<double> L64 = equal_error<double>(k.path, err_t, &err64);
    Linear<float> L32 = equal_error<float>(k.path, err_t, &err32);

    // phase sequences: the executor's (1 kHz, 2 s period) and random
    const int E = 200000;
    std::vector<uint64_t> seq_q(E), rnd_q(E);
    std::vector<double> seq(E), rnd(E);
    std::vector<float> seqf(E), rndf(E);
    std::mt19937_64 rng(1);
    for (int i = 0; i < E; i++) {
        seq_q[i] = uint64_t(((unsigned __int128)(uint64_t)i << 64) / 2000);  // i / 2000 of a cycle
        rnd_q[i] = rng();
        seq[i] = double(seq_q[i] >> 11) / 9007199254740992.0;
        rnd[i] = double(rnd_q[i] >> 11) / 9007199254740992.0;
        seqf[i] = float(seq[i]);
        rndf[i] = float(rnd[i]);
    }
    auto run_table = [&](const std::vector<uint64_t> &qs) {
        return [&t, &qs](int n) {
            vsa_interp_cursor c;
            vsa_interp_init(&c, &t, qs[0]);
            int32_t p[6];
            float d[6];
            double s = 0;
            for (int i = 0; i < n; i++) {
                vsa_interp_eval(&c, qs[i], p, d);
                s += double(p[i % 6]) + double(d[(i + 3) % 6]);
            }
            return s;
        };
    };
    auto run_lin64 = [&](const std::vector<double> &us) {
        return [&L64, &us](int n) {
            double p[6], d[6], s = 0;
            for (int i = 0; i < n; i++) {
                L64.eval(us[i], p, d);
                s += p[i % 6] + d[(i + 3) % 6];
            }
            return s;
        };
    };
    auto run_lin32 = [&](const std::vector<float> &us) {
        return [&L32, &us](int n) {
            float p[6], d[6];
            double s = 0;
            for (int i = 0; i < n; i++) {
                L32.eval(us[i], p, d);
                s += double(p[i % 6]) + double(d[(i + 3) % 6]);
            }
            return s;
        };
    };
    const char *names[2] = {"executor order", "random phases"};
    for (int o = 0; o < 2; o++) {
        std::vector<double> tt, t32, t64, r32, r64;
        for (int warm = 0; warm < 3; warm++) {  // caches, branch predictors, clock
            time_ns_per_eval(run_table(o ? rnd_q : seq_q), E);
            time_ns_per_eval(run_lin32(o ? rndf : seqf), E);
            time_ns_per_eval(run_lin64(o ? rnd : seq), E);
        }
        for (int round = 0; round < 31; round++) {
            double a = time_ns_per_eval(run_table(o ? rnd_q : seq_q), E);
            double b = time_ns_per_eval(run_lin32(o ? rndf : seqf), E);
            double c = time_ns_per_eval(run_lin64(o ? rnd : seq), E);
            tt.push_back(a);
            t32.push_back(b);
            t64.push_back(c);
            r32.push_back(a / b);
            r64.push_back(a / c);
        }
        std::printf("bench: %-8s %-14s: table %5.1f ns, linear float32 %5.1f ns, float64 %5.1f ns per evaluation of "
                    "6 channels; table/float32 %.2f (p10 %.2f, p90 %.2f)%s, table/float64 %.2f (p10 %.2f, p90 %.2f)\n",
                    k.name.c_str(), names[o], median(tt), median(t32), median(t64), median(r32), pct(r32, 0.1),
                    pct(r32, 0.9), (o == 0 ? (median(r32) <= 2.0 ? " [goal <= 2: met]" : " [goal <= 2: MISSED]") : ""),
                    median(r64), pct(r64, 0.1), pct(r64, 0.9));
    }
    uint32_t shift_max = 0;
    for (int c = 0; c < 6; c++) shift_max = std::max<uint32_t>(shift_max, t.ch[c].slope_shift);
    const double r64s = double(L64.bytes()) / double(k.buf.size()), r32s = double(L32.bytes()) / double(k.buf.size());
    const bool reference = k.name.rfind("gamma", 0) == 0;  // the goals are the reference tables'
    std::printf("bench: %-8s sizes at equal error (%.3g rad, as the executor evaluates it): table %zu B (%u knots), "
                "linear float64 %zu B (%zu intervals, %.3g rad), float32 %zu B (%zu intervals, %.3g rad): "
                "%.1fx and %.1fx smaller%s\n",
                k.name.c_str(), err_t, k.buf.size(), t.knot_count, L64.bytes(), L64.n, err64, L32.bytes(), L32.n,
                err32, r64s, r32s,
                !reference ? ""
                : (r64s >= 20 && r32s >= 10 && k.buf.size() <= 1024) ? " [goals <= 1024 B, >= 20x, >= 10x: met]"
                                                                      : " [goals <= 1024 B, >= 20x, >= 10x: MISSED]");
    // the error budget of the numeric profile on this table (vsa_interp.c)
    double budget = 0, fb = 0;
    for (int c = 0; c < 6; c++)
        for (uint32_t i = 0; i < t.knot_count; i++) {
            const double h = double(vsa_table_segment_length(&t, i)) / 4294967296.0;
            const double f = vsa_ref_float_bound(&t, i, unsigned(c));
            fb = std::max(fb, f);
            budget = std::max(budget, 1.0 + h * std::ldexp(1.0, int(t.ch[c].slope_shift) - 3) + f);
        }
    std::printf("bench: %-8s error budget besides the interpolation: %.2f counts = %.2g rad (knot rounding 0.5, "
                "slope steps up to 2^%u, binary32 evaluation <= %.3f counts, command rounding 0.5); table tolerance "
                "%.3g rad, achieved %.3g rad\n",
                k.name.c_str(), budget, budget * VSA_RAD_PER_COUNT, shift_max, fb, double(t.tolerance),
                double(t.max_error));
    return (err64 <= err_t && err32 <= err_t) ? 0 : 1;
}

}  // namespace

int main(int argc, char **argv)
{
    std::printf("bench: the lookup table (format v2, periodic C1 cubic Hermite, the executor's cursor: int32 counts, "
                "binary32) against dense linear tables of equal error, float32 and float64, side by side, medians "
                "of 31 rounds\n");
    std::vector<Case> cases;
    for (char which : {'A', 'B'}) {
        vsa_writer_report rep;
        Case k{std::string("path ") + which, build_table(which, 1e-4, &rep),
               [which](double u, double p[6]) {
                   double d[6];
                   path_eval(which, u, p, d);
               }};
        if (k.buf.empty()) {
            std::fprintf(stderr, "bench: table for path %c failed: %s\n", which, rep.message);
            return 1;
        }
        cases.push_back(k);
    }
    std::vector<CsvPath> csv(size_t(argc / 2));
    for (int i = 1; i + 1 < argc; i += 2) {
        const std::string dir = argv[i + 1];
        CsvPath &cp = csv[size_t(i / 2)];
        if (!cp.load(dir + "/path.csv")) return 1;
        FILE *f = std::fopen((dir + "/table.bin").c_str(), "rb");
        if (f == nullptr) {
            std::perror((dir + "/table.bin").c_str());
            return 1;
        }
        std::vector<uint8_t> buf(VSA_TABLE_MAX_FILE_SIZE + 1);
        buf.resize(std::fread(buf.data(), 1, buf.size(), f));
        std::fclose(f);
        const CsvPath *pp = &cp;
        cases.push_back(Case{argv[i], buf, [pp](double u, double p[6]) { pp->eval(u, p); }});
    }
    int rc = 0;
    for (const Case &k : cases) rc |= bench_case(k);

    // the executor's step in RUN (state machine + evaluation), for the loop budget
    {
        std::vector<uint8_t> buf = build_table('B');
        vsa_table t;
        vsa_table_open(&t, buf.data(), buf.size(), nullptr);
        vsa_exec_config cfg;
        vsa_exec_config_default(&cfg);
        for (int32_t &v : cfg.vmax) v = vsa_pos_from_rad(20.0);
        cfg.period_ns = 4000000000ull;
        vsa_exec ex;
        vsa_exec_init(&ex, &cfg, &t);
        vsa_exec_input in;
        std::memset(&in, 0, sizeof in);
        vsa_interp_eval_at(&t, 0, in.meas, nullptr);  // the joints stand at the path's start
        vsa_exec_output out;
        in.fresh_mask = 7;
        in.elapsed_ticks = 1;
        in.cmd_tick = 1;   // every call a command period: the following check runs on every call
        in.requests = VSA_REQ_START;
        vsa_exec_step(&ex, &in, &out);
        in.requests = 0;
        for (int i = 0; i < 8000; i++) {
            vsa_exec_step(&ex, &in, &out);
            std::memcpy(in.meas, out.pos, sizeof in.meas);
        }
        if (out.mode != VSA_MODE_RUN) {
            std::fprintf(stderr, "bench: the executor did not reach RUN (mode %u)\n", unsigned(out.mode));
            return 1;
        }
        std::vector<double> ts, te, ratio;
        vsa_interp_cursor cur;
        vsa_interp_init(&cur, &t, ex.phase.q);
        for (int r = 0; r < 31; r++) {
            double a = time_ns_per_eval(
                [&](int n) {
                    for (int i = 0; i < n; i++) {
                        vsa_exec_step(&ex, &in, &out);
                        std::memcpy(in.meas, out.pos, sizeof in.meas);
                    }
                    return double(out.mode);
                },
                100000);
            // the cursor alone over the same phases, for the share of the evaluation
            uint64_t q0 = ex.phase.q;
            double b = time_ns_per_eval(
                [&](int n) {
                    int32_t p[6];
                    float d[6];
                    double s = 0;
                    for (int i = 0; i < n; i++) {
                        vsa_interp_eval(&cur, q0 + uint64_t(i) * (UINT64_MAX / 4000u), p, d);
                        s += double(p[i % 6]);
                    }
                    return s;
                },
                100000);
            ts.push_back(a);
            te.push_back(b);
            ratio.push_back(a / b);
        }
        std::printf("bench: vsa_exec_step in RUN: %.1f ns per tick median (p90 %.1f) [goal <= 30 ns: %s]; the "
                    "cursor's evaluation alone %.1f ns (step/evaluation %.1f); sizeof(vsa_exec) = %zu B, "
                    "sizeof(vsa_table) = %zu B, sizeof(vsa_interp_cursor) = %zu B\n",
                    median(ts), pct(ts, 0.9), median(ts) <= 30 ? "met" : "MISSED", median(te), median(ratio),
                    sizeof(vsa_exec), sizeof(vsa_table), sizeof(vsa_interp_cursor));
    }
    return rc;
}
