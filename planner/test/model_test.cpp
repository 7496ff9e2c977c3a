// Tests of the robot model (model.hpp, self_motion.hpp): analytic derivatives
// against finite differences, and round trips of every map with an inverse.
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "vsaplan/instantaneous.hpp"
#include "vsaplan/self_motion.hpp"

using namespace vsaplan;

namespace {
Vec6 random_q(std::mt19937& g) {
  std::uniform_real_distribution<double> ang(-M_PI, M_PI), c(0.01, 3.0);
  Vec6 q;
  q << ang(g), ang(g), ang(g), c(g), c(g), c(g);
  return q;
}
}  // namespace

TEST(Model, JacobianMatchesCentralDifferences) {
  Robot r;
  std::mt19937 g(1);
  for (int n = 0; n < 200; ++n) {
    const Vec6 q = random_q(g);
    const Mat56 J = jacobian(r, q);
    Mat56 Jfd;
    for (int k = 0; k < 6; ++k) {
      const double h = 1e-6 * std::max(1.0, std::abs(q[k]));
      Vec6 a = q, b = q;
      a[k] += h;
      b[k] -= h;
      Jfd.col(k) = (forward(r, a) - forward(r, b)) / (2 * h);
    }
    EXPECT_LT((J - Jfd).norm() / J.norm(), 1e-7) << "at q = " << q.transpose();
  }
}

TEST(Model, JacobianDotMatchesDifferenceOfJacobians) {
  Robot r;
  std::mt19937 g(2);
  std::normal_distribution<double> nd;
  for (int n = 0; n < 100; ++n) {
    const Vec6 q = random_q(g);
    Vec6 qd;
    for (int k = 0; k < 6; ++k) qd[k] = nd(g);
    const double h = 1e-6;
    const Mat56 fd = (jacobian(r, q + h * qd) - jacobian(r, q - h * qd)) / (2 * h);
    const Mat56 Jd = jacobian_dot(r, q, qd);
    EXPECT_LT((Jd - fd).norm() / std::max(1.0, Jd.norm()), 1e-7);
  }
}

TEST(Model, IkRoundTripOnBothElbows) {
  Robot r;
  std::mt19937 g(3);
  std::uniform_real_distribution<double> u(-1, 1), ang(-M_PI, M_PI);
  int tested = 0;
  for (int n = 0; n < 500; ++n) {
    const Vec2 xp(0.7 * u(g), 0.7 * u(g));
    const double psi = ang(g);
    for (int e = 0; e < 2; ++e) {
      const auto qp = ik_psi(r, xp, psi, e);
      if (!qp) continue;
      ++tested;
      const auto p = joint_points(r, *qp);
      EXPECT_LT((p[3] - xp).norm(), 1e-12);
      EXPECT_NEAR(wrap_pi((*qp).sum() - psi), 0.0, 1e-12);
      EXPECT_EQ((*qp)[1] < 0, e == kElbowUp);
      // Elbow-up: p1 left of the directed line base -> wrist.
      const Vec2 w = p[2];
      EXPECT_EQ(cross2(w, p[1]) > 0, e == kElbowUp);
    }
  }
  EXPECT_GT(tested, 300);
}

TEST(Model, ComplianceSynthesisRoundTrip) {
  Robot r;
  std::mt19937 g(4);
  for (int n = 0; n < 200; ++n) {
    const Vec6 q = random_q(g);
    const Vec3 xc = task_compliance(twists(r, q.head<3>()), q.tail<3>());
    const Vec3 qc = synthesize_compliance(r, q.head<3>(), xc);
    // Conditioning varies with the configuration; near alignments it is poor.
    const double cond = compliance_map(twists(r, q.head<3>())).jacobiSvd().singularValues().maxCoeff() /
                        compliance_map(twists(r, q.head<3>())).jacobiSvd().singularValues().minCoeff();
    EXPECT_LT((qc - q.tail<3>()).norm(), 1e-13 * cond * q.tail<3>().norm() + 1e-12);
  }
}

TEST(Model, ActuatorMapRoundTripAndProfile) {
  Robot r;
  std::mt19937 g(5);
  for (int n = 0; n < 100; ++n) {
    const Vec6 q = random_q(g);
    EXPECT_LT((from_actuator(r, actuator(r, q)) - q).norm(), 1e-12);
  }
  Vec6 q;
  q << 0, 0, 0, 0.001, 10, 1;
  const Vec6 phi = actuator(r, q);
  EXPECT_NEAR(phi[3], 0.0, 1e-15);
  EXPECT_NEAR(phi[4], std::log(1e4) / 5.86, 1e-12);  // ~ pi/2
  EXPECT_NEAR(phi[4], M_PI / 2, 0.005);
}

TEST(Model, WeightedPseudoInverseIsARightInverseWithMinimumActuatorNorm) {
  Robot r;
  std::mt19937 g(6);
  std::normal_distribution<double> nd;
  for (int n = 0; n < 50; ++n) {
    const Vec6 q = random_q(g);
    const auto Jp = weighted_pinv(r, q);
    const Mat56 J = jacobian(r, q);
    const Vec6 gq = actuator_gain(r, q);
    const auto sv = (J * gq.cwiseInverse().asDiagonal()).jacobiSvd().singularValues();
    EXPECT_LT((J * Jp - Eigen::Matrix<double, 5, 5>::Identity()).norm(), 1e-13 * sv[0] / sv[4]);
    // Any other solution qd + null-space motion has a larger actuator-velocity norm.
    Vec5 xd;
    for (int k = 0; k < 5; ++k) xd[k] = nd(g);
    const Vec6 qd = Jp * xd;
    Eigen::FullPivLU<Mat56> lu(J);
    const Vec6 nul = lu.kernel().col(0);
    const Vec6 gain = actuator_gain(r, q);
    const double base = (gain.cwiseProduct(qd)).squaredNorm();
    for (double s : {-1e-2, 1e-2, 0.3})
      EXPECT_GT((gain.cwiseProduct(qd + s * nul)).squaredNorm(), base);
  }
}

// sns_pinv's own triangular solves give the numbers of Eigen's LLT::solve bit for bit
// (so its speed-up changed no plan), the sigma_min lower bound with them; checked on
// random configurations, locked and unlocked variables, and on the rank-loss path.
TEST(Model, SnsPinvIsEigensCholeskyPseudoInverseBitForBit) {
  Robot r;
  std::mt19937 g(7);
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  int compared = 0;
  for (int n = 0; n < 4000; ++n) {
    const Vec6 q = random_q(g);
    LockMask lock = no_locks();
    if (n % 7 < 6) lock[n % 7] = n % 3 == 0;
    Vec6 wih = actuator_gain(r, q).cwiseInverse();
    for (int i = 0; i < 6; ++i)
      if (lock[i]) wih[i] = 0;
    const Mat56 Jw = jacobian(r, q) * wih.asDiagonal();
    const Mat5 A = Jw * Jw.transpose();
    const Eigen::LLT<Mat5> llt(A);
    if (llt.info() != Eigen::Success) continue;
    const Vec5 d = llt.matrixLLT().diagonal();
    if (!(d.minCoeff() > 1e-6 * d.maxCoeff())) continue;
    const Eigen::Matrix<double, 6, 5> want = wih.asDiagonal() * (Jw.transpose() * llt.solve(Mat5::Identity()));
    const double want_lb = 1.0 / Mat5(llt.matrixL().solve(Mat5::Identity())).norm();
    double sigma = 0;
    const Eigen::Matrix<double, 6, 5> got = sns_pinv(r, q, lock, &sigma), got2 = sns_pinv(r, q, lock);
    ASSERT_EQ(std::memcmp(got.data(), want.data(), sizeof want), 0) << "q " << q.transpose();
    ASSERT_EQ(std::memcmp(got2.data(), want.data(), sizeof want), 0) << "q " << q.transpose();
    if (want_lb > 1e-4) {
      EXPECT_EQ(sigma, want_lb);
    }
    ++compared;
  }
  EXPECT_GT(compared, 3000);
}
