// Kinematic self-motion and compliance synthesis (PLANNER.md section 4, items 1-2).
//
// At a task instant the kinematic self-motion is parameterised by the hand
// orientation psi = th_3 and the elbow branch: the wrist point w = xp - l3 (cos psi,
// sin psi) fixes qp1, qp2 by 2R inverse kinematics and qp3 = psi - qp1 - qp2.
// Elbow-up (kElbowUp) is the branch with the elbow p1 left of the directed line
// base -> wrist, i.e. qp2 < 0. Compliances follow uniquely, qc = A(qp)^-1 xc,
// except at twist alignments where A is singular.
#pragma once
#include <optional>

#include "vsaplan/model.hpp"
#include "vsaplan/task.hpp"

namespace vsaplan {

enum Elbow : int { kElbowUp = 0, kElbowDown = 1 };
inline const char* elbow_name(int e) { return e == kElbowUp ? "up" : "down"; }

/// 2R inverse kinematics for hand position xp and orientation psi on an elbow
/// branch; empty when the wrist point is out of reach.
std::optional<Vec3> ik_psi(const Robot& r, const Vec2& xp, double psi, int elbow);

/// The arm on the self-motion at psi: joint angles and joint points p0..p3.
struct ArmPose {
  Vec3 qp;
  std::array<Vec2, 4> p;  ///< base, elbow, wrist, hand (= xp)
};

/// ik_psi() with the joint points, found from the same triangle as the angles
/// (no forward kinematics: this is the cheap way to the twists on a self-motion).
std::optional<ArmPose> ik_pose(const Robot& r, const Vec2& xp, double psi, int elbow);

/// Twists (eq. 2.2) of the self-motion configuration at psi, or empty out of reach.
std::optional<Mat23> twists_psi(const Robot& r, const Vec2& xp, double psi, int elbow);

/// Compliance synthesis qc = A(qp)^-1 xc (exact 3x3 solve; huge near alignments).
Vec3 synthesize_compliance(const Robot& r, const Vec3& qp, const Vec3& xc);

/// Full configuration on the self-motion at task value x, or empty out of reach.
std::optional<Vec6> self_motion_config(const Robot& r, const Vec5& x, double psi, int elbow);

/// Its compliances alone, as self_motion_config() computes them (no joint angles:
/// the cheap test of the qc limits along a self-motion).
std::optional<Vec3> self_motion_compliance(const Robot& r, const Vec5& x, double psi, int elbow);

/// Orientation psi of a configuration (th_3 = qp1 + qp2 + qp3), wrapped to (-pi, pi].
inline double psi_of(const Vec6& q) { return wrap_pi(q[0] + q[1] + q[2]); }

/// Elbow branch of a configuration (sign of qp2 after wrapping).
inline int elbow_of(const Vec6& q) { return wrap_pi(q[1]) < 0 ? kElbowUp : kElbowDown; }

}  // namespace vsaplan
