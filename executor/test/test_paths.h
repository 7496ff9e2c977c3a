// test_paths.h -- synthetic periodic paths of the planner's character, for tests
// and benches: phi1..3 in about [-pi, pi] moving 1-3 rad per cycle, phi4..6 in
// [0, ~1.57]. Path "A" has no winding; path "B" turns joint 1 once forward and
// joint 3 once backward per cycle (k = +1, -1), like a crank; path "C" is "A"
// with a ripple of 16 periods per cycle on every channel (tables of hundreds of
// knots, several per index cell).
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "table_writer.h"
#include "vsa_interp.h"
#include "vsa_ref.h"
#include "vsa_table.h"

namespace vsatest {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;

// Analytic path: value and derivative dphi/du of channel c at u (any real u;
// winding channels keep growing by 2*pi*k per unit phase).
inline void path_eval_c(double u, double p[6], double dp[6]);

inline void path_eval(char which, double u, double p[6], double dp[6])
{
    if (which == 'C') return path_eval_c(u, p, dp);
    const double w = kTwoPi;
    if (which == 'A') {
        p[0] = 0.9 * std::sin(w * u) + 0.35 * std::cos(2 * w * u) + 0.2;
        dp[0] = 0.9 * w * std::cos(w * u) - 0.35 * 2 * w * std::sin(2 * w * u);
        p[1] = -1.1 * std::sin(w * u + 0.5) + 0.15 * std::sin(3 * w * u) - 0.4;
        dp[1] = -1.1 * w * std::cos(w * u + 0.5) + 0.15 * 3 * w * std::cos(3 * w * u);
        p[2] = 0.6 * std::cos(w * u - 0.3) + 0.1 * std::sin(5 * w * u) + 0.3;
        dp[2] = -0.6 * w * std::sin(w * u - 0.3) + 0.1 * 5 * w * std::cos(5 * w * u);
    } else {
        p[0] = -kPi + w * u + 0.4 * std::sin(w * u);
        dp[0] = w + 0.4 * w * std::cos(w * u);
        p[1] = 0.8 * std::sin(w * u + 1.0) - 0.2 * std::cos(2 * w * u) + 0.5;
        dp[1] = 0.8 * w * std::cos(w * u + 1.0) + 0.2 * 2 * w * std::sin(2 * w * u);
        p[2] = kPi - w * u + 0.25 * std::sin(2 * w * u);
        dp[2] = -w + 0.25 * 2 * w * std::cos(2 * w * u);
    }
    for (int j = 0; j < 3; j++) {
        double a = (which == 'A') ? 0.45 : 0.6, ph = 0.7 * j + (which == 'A' ? 0.0 : 0.4);
        p[3 + j] = 0.78 + a * std::sin(w * u + ph) + 0.08 * std::sin(3 * w * u + j);
        dp[3 + j] = a * w * std::cos(w * u + ph) + 0.08 * 3 * w * std::cos(3 * w * u + j);
    }
}

inline void path_eval_c(double u, double p[6], double dp[6])
{
    path_eval('A', u, p, dp);
    const double w = 16 * kTwoPi;
    for (int c = 0; c < 6; c++) {
        p[c] += 0.08 * std::sin(w * u + c);
        dp[c] += 0.08 * w * std::cos(w * u + c);
    }
}

inline int path_winding(char which, int c)
{
    if (which != 'B') return 0;
    return c == 0 ? 1 : (c == 2 ? -1 : 0);
}

struct Samples {
    std::vector<double> u, phi;
    size_t n = 0;
};

inline Samples path_samples(char which, size_t rows = 2001)
{
    Samples s;
    s.n = rows;
    s.u.resize(rows);
    s.phi.resize(rows * 6);
    for (size_t r = 0; r < rows; r++) {
        double u = (r + 1 == rows) ? 1.0 : double(r) / double(rows - 1);
        double p[6], dp[6];
        path_eval(which, u, p, dp);
        s.u[r] = u;
        for (int c = 0; c < 6; c++) s.phi[r * 6 + c] = p[c];
    }
    return s;
}

// Limits used by the tests: tight around the paths (winding joints span their turn).
inline void path_limits(char which, vsa_writer_params *p)
{
    for (int c = 0; c < 3; c++) {
        p->pos_min[c] = -4.0;
        p->pos_max[c] = 4.0;
    }
    if (which == 'B') {
        p->pos_min[0] = -4.0, p->pos_max[0] = 4.0;
        p->pos_min[2] = -4.0, p->pos_max[2] = 4.0;
    }
    for (int c = 3; c < 6; c++) {
        p->pos_min[c] = -0.1;
        p->pos_max[c] = 1.67;
    }
}

inline std::vector<uint8_t> build_table(char which, double tol = 1e-4, vsa_writer_report *rep_out = nullptr,
                                        size_t rows = 2001)
{
    Samples s = path_samples(which, rows);
    vsa_writer_params p;
    vsa_writer_params_default(&p);
    p.tolerance = tol;
    p.cost = which == 'A' ? 1.25 : 2.5;
    p.task_hash = which == 'A' ? 0x1111222233334444ull : 0x5555666677778888ull;
    path_limits(which, &p);
    uint8_t *buf = nullptr;
    size_t len = 0;
    vsa_writer_report rep;
    vsa_writer_status st = vsa_table_build(s.u.data(), s.phi.data(), s.n, &p, &buf, &len, &rep);
    if (rep_out) *rep_out = rep;
    if (st != VSA_WRITER_OK) return {};
    std::vector<uint8_t> v(buf, buf + len);
    vsa_writer_free(buf);
    return v;
}

}  // namespace vsatest
