// eval_bench.cc -- cost per evaluation of all six channels (positions and
// speeds) from the lookup table, against a naive baseline: a dense uniform
// float64 table with linear interpolation whose error is no larger than the
// lookup table's. Both run side by side in one process, interleaved over many
// rounds; we report medians and the ratio, and the size of both tables.
// Spec: issue 5 ("make bench").
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "test_paths.h"
#include "vsa_exec.h"

using namespace vsatest;
using Clock = std::chrono::steady_clock;

namespace {

// Naive baseline: N+1 rows of 6 doubles over u in [0,1], linear interpolation.
struct Linear {
    size_t n = 0;
    std::vector<double> a;  // (n+1) x 6
    void build(char which, size_t N)
    {
        n = N;
        a.resize((N + 1) * 6);
        for (size_t i = 0; i <= N; i++) {
            double p[6], d[6];
            path_eval(which, double(i) / double(N), p, d);
            for (int c = 0; c < 6; c++) a[i * 6 + c] = p[c];
        }
    }
    inline void eval(double u, double *pos, double *vel) const
    {
        double x = u * double(n);
        size_t i = size_t(x);
        if (i >= n) i = n - 1;
        double f = x - double(i);
        const double *r0 = &a[i * 6], *r1 = r0 + 6;
        for (int c = 0; c < 6; c++) {
            double d = r1[c] - r0[c];
            pos[c] = r0[c] + f * d;
            vel[c] = d * double(n);
        }
    }
    size_t bytes() const { return a.size() * sizeof(double); }
};

// Max |approximation - analytic path| over all channels on a dense grid.
template <class Eval> double max_error(char which, Eval &&eval)
{
    double worst = 0;
    const int M = 200003;
    for (int i = 0; i < M; i++) {
        double u = (i + 0.5) / M, p[6], d[6], q[6], dq[6];
        path_eval(which, u, p, d);
        eval(u, q, dq);
        for (int c = 0; c < 6; c++) worst = std::max(worst, std::fabs(q[c] - p[c]));
    }
    return worst;
}

double max_error_linear(const Linear &L, char which)
{
    return max_error(which, [&L](double u, double *q, double *dq) { L.eval(u, q, dq); });
}

double max_error_table(const vsa_table &t, char which)
{
    return max_error(which, [&t](double u, double *q, double *dq) { vsa_table_eval(&t, u, q, dq); });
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

}  // namespace

int main()
{
    std::printf("bench: lookup table (periodic C1 cubic Hermite, int32 knots) vs naive dense float64 linear table\n");
    std::printf("bench: same error, evaluation of all 6 channels (position and speed), side by side, medians of 31 rounds\n");
    int rc = 0;
    for (char which : {'A', 'B'}) {
        vsa_writer_report rep;
        std::vector<uint8_t> buf = build_table(which, 1e-4, &rep);
        vsa_table t;
        if (buf.empty() || vsa_table_open(&t, buf.data(), buf.size(), nullptr) != VSA_TABLE_OK) {
            std::fprintf(stderr, "bench: table for path %c failed: %s\n", which, rep.message);
            return 1;
        }
        const double err_t = max_error_table(t, which);
        // smallest N whose linear error is <= the table's (error ~ 1/N^2: bracket then bisect)
        size_t lo = 8, hi = 16;
        Linear L;
        for (;;) {
            L.build(which, hi);
            if (max_error_linear(L, which) <= err_t) break;
            lo = hi;
            hi *= 2;
        }
        while (hi - lo > 1) {
            size_t mid = (lo + hi) / 2;
            L.build(which, mid);
            if (max_error_linear(L, which) <= err_t) hi = mid;
            else lo = mid;
        }
        L.build(which, hi);
        const double err_l = max_error_linear(L, which);

        // Phase sequences: the executor's (1 kHz, 2 s period: small steps) and random.
        const int E = 200000;
        std::vector<double> seq(E), rnd(E);
        std::vector<uint64_t> seq_q(E), rnd_q(E);
        std::mt19937_64 rng(1);
        for (int i = 0; i < E; i++) {
            seq[i] = std::fmod(i * 0.0005, 1.0);
            rnd[i] = double(rng() >> 11) / 9007199254740992.0;
            seq_q[i] = vsa_phase_from_double(seq[i]);
            rnd_q[i] = vsa_phase_from_double(rnd[i]);
        }
        auto run_table = [&](const std::vector<uint64_t> &qs) {
            return [&t, &qs](int n) {
                double p[6], d[6], s = 0;
                for (int i = 0; i < n; i++) {
                    vsa_table_eval_q64(&t, qs[i], p, d);
                    s += p[i % 6] + d[(i + 3) % 6];
                }
                return s;
            };
        };
        auto run_lin = [&](const std::vector<double> &us) {
            return [&L, &us](int n) {
                double p[6], d[6], s = 0;
                for (int i = 0; i < n; i++) {
                    L.eval(us[i], p, d);
                    s += p[i % 6] + d[(i + 3) % 6];
                }
                return s;
            };
        };
        const char *names[2] = {"executor order", "random phases"};
        for (int k = 0; k < 2; k++) {
            std::vector<double> tt, tl, ratio;
            for (int round = 0; round < 31; round++) {
                double a = time_ns_per_eval(run_table(k ? rnd_q : seq_q), E);
                double b = time_ns_per_eval(run_lin(k ? rnd : seq), E);
                tt.push_back(a);
                tl.push_back(b);
                ratio.push_back(a / b);
            }
            std::printf("bench: path %c, %-14s: table %6.1f ns/eval (p90 %6.1f), linear %6.1f ns/eval (p90 %6.1f), "
                        "ratio table/linear median %.2f (p10 %.2f, p90 %.2f)\n",
                        which, names[k], median(tt), pct(tt, 0.9), median(tl), pct(tl, 0.9), median(ratio),
                        pct(ratio, 0.1), pct(ratio, 0.9));
        }
        std::printf("bench: path %c sizes at equal error: table %zu bytes (%u knots, max error %.3g rad), linear "
                    "float64 %zu bytes (%zu intervals, max error %.3g rad): %.1fx smaller\n",
                    which, buf.size(), t.knot_count, err_t, L.bytes(), L.n, err_l, double(L.bytes()) / buf.size());
        if (!(err_l <= err_t)) rc = 1;
    }
    // executor step cost (state machine + evaluation), for the loop budget
    {
        std::vector<uint8_t> buf = build_table('B');
        vsa_table t;
        vsa_table_open(&t, buf.data(), buf.size(), nullptr);
        vsa_exec_config cfg;
        vsa_exec_config_default(&cfg);
        for (int32_t &v : cfg.vmax) v = vsa_pos_from_rad(20.0);
        vsa_exec ex;
        vsa_exec_init(&ex, &cfg, &t);
        vsa_exec_input in;
        std::memset(&in, 0, sizeof in);
        double p0[VSA_NUM_CHANNELS];
        vsa_table_eval(&t, 0, p0, nullptr);
        for (int c = 0; c < VSA_NUM_CHANNELS; c++) in.meas[c] = vsa_pos_from_rad(p0[c]);
        vsa_exec_output out;
        in.fresh_mask = 7;
        in.elapsed_ticks = 1;
        in.cmd_tick = 1;   // every call a command period: the following check runs on every call
        in.requests = VSA_REQ_START;
        vsa_exec_step(&ex, &in, &out);
        in.requests = 0;
        for (int i = 0; i < 5000; i++) {
            vsa_exec_step(&ex, &in, &out);
            std::memcpy(in.meas, out.pos, sizeof in.meas);
        }
        std::vector<double> ts;
        for (int r = 0; r < 31; r++)
            ts.push_back(time_ns_per_eval(
                [&](int n) {
                    for (int i = 0; i < n; i++) {
                        vsa_exec_step(&ex, &in, &out);
                        std::memcpy(in.meas, out.pos, sizeof in.meas);
                    }
                    return out.pos[0];
                },
                100000));
        std::printf("bench: vsa_exec_step in RUN: %.1f ns/tick median (p90 %.1f); sizeof(vsa_exec) = %zu bytes, "
                    "sizeof(vsa_table) = %zu bytes\n",
                    median(ts), pct(ts, 0.9), sizeof(vsa_exec), sizeof(vsa_table));
    }
    return rc;
}
