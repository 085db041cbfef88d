// Property tests of the twist kinematics (paper §3.1): exp/log, the adjoint identity, analytic
// Jacobians against central differences, FK of the zero pose, limits. Fixed seeds throughout.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <unsupported/Eigen/MatrixFunctions>

#include "modelcap/body/kinematics.hpp"

namespace modelcap {
namespace {

Eigen::Vector3d randomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

// Twists with |w| spread over tiny, ordinary and near-pi angles.
std::vector<Twist> sampleTwists(std::mt19937& rng) {
  std::vector<Twist> out;
  std::uniform_real_distribution<double> u(-1.0, 1.0), ang(0.0, M_PI - 1e-3);
  const double special[] = {0.0, 1e-12, 1e-9, 1e-6, 5e-5, 1e-4, 2e-4, 1e-2, M_PI / 2,
                            M_PI - 1e-2, M_PI - 1e-3, M_PI - 1e-5, M_PI - 1e-7};
  for (double a : special) {
    for (int k = 0; k < 4; ++k) out.emplace_back(Eigen::Vector3d(u(rng), u(rng), u(rng)), randomUnit(rng) * a);
  }
  for (int k = 0; k < 200; ++k) out.emplace_back(Eigen::Vector3d(u(rng), u(rng), u(rng)) * 2.0, randomUnit(rng) * ang(rng));
  return out;
}

SE3 randomSE3(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), ang(0.0, M_PI);
  return SE3(expSO3(randomUnit(rng) * ang(rng)), Eigen::Vector3d(u(rng), u(rng), u(rng)));
}

TEST(Twist, HatVeeRoundTrip) {
  std::mt19937 rng(1);
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3d w = randomUnit(rng) * 3.0, x = randomUnit(rng);
    EXPECT_TRUE(vee(hat(w)).isApprox(w));
    EXPECT_TRUE((hat(w) * x).isApprox(w.cross(x)));
    const Twist xi(randomUnit(rng), w);
    const Twist back = Twist::vee(xi.hat());
    EXPECT_TRUE(back.v.isApprox(xi.v) && back.w.isApprox(xi.w));
  }
}

TEST(Twist, ExpMatchesTheSeriesOfEquation7) {
  std::mt19937 rng(2);
  for (const Twist& xi : sampleTwists(rng)) {
    const Eigen::Matrix4d series = xi.hat().exp();  // I + xi^ + xi^2/2! + ...
    EXPECT_LT((expSE3(xi).matrix() - series).cwiseAbs().maxCoeff(), 1e-9) << xi.vector().transpose();
  }
}

TEST(Twist, ExpMatchesClosedFormOfEquation8ForUnitAxes) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ang(-3.0, 3.0);
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector3d w = randomUnit(rng), v = randomUnit(rng) * 0.7;
    const double th = ang(rng);
    const Eigen::Matrix3d R = Eigen::Matrix3d::Identity() + hat(w) * std::sin(th) + hat(w) * hat(w) * (1 - std::cos(th));
    const Eigen::Vector3d t = (Eigen::Matrix3d::Identity() - R) * w.cross(v) + w * w.dot(v) * th;
    const SE3 g = expSE3(Twist(v, w) * th);
    EXPECT_TRUE(g.R.isApprox(R, 1e-12));
    EXPECT_LT((g.t - t).norm(), 1e-12);
  }
}

TEST(Twist, ExpOfLogIsIdentity) {
  std::mt19937 rng(4);
  for (const Twist& xi : sampleTwists(rng)) {
    const SE3 g = expSE3(xi);
    EXPECT_TRUE(expSE3(logSE3(g)).isApprox(g, 1e-9)) << xi.vector().transpose();
  }
  for (int k = 0; k < 200; ++k) {
    const SE3 g = randomSE3(rng);
    EXPECT_TRUE(expSE3(logSE3(g)).isApprox(g, 1e-9));
  }
  // Exactly pi.
  const SE3 flip(expSO3(Eigen::Vector3d(0, M_PI, 0)), Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_TRUE(expSE3(logSE3(flip)).isApprox(flip, 1e-9));
}

TEST(Twist, LogOfExpIsIdentityBelowPi) {
  std::mt19937 rng(5);
  for (const Twist& xi : sampleTwists(rng)) {
    const Twist back = logSE3(expSE3(xi));
    // Near pi the angle is ill-conditioned in v; allow a looser bound there.
    const double tol = xi.w.norm() > M_PI - 1e-4 ? 1e-5 : 1e-9;
    EXPECT_LT((back.vector() - xi.vector()).norm(), tol) << xi.vector().transpose();
  }
}

TEST(Twist, AdjointIdentity) {
  std::mt19937 rng(6);
  for (int k = 0; k < 100; ++k) {
    const SE3 g = randomSE3(rng);
    const Twist xi(randomUnit(rng), randomUnit(rng) * 1.3);
    const SE3 lhs = g * expSE3(xi) * g.inverse();
    const Twist adXi = adjoint(g, xi);
    EXPECT_TRUE(lhs.isApprox(expSE3(adXi), 1e-10));
    EXPECT_TRUE((adjoint(g) * xi.vector()).isApprox(adXi.vector(), 1e-12));
    // Matrix form: Ad_g xi^ = g xi^ g^-1.
    EXPECT_TRUE((g.matrix() * xi.hat() * g.inverse().matrix()).isApprox(adXi.hat(), 1e-12));
  }
}

TEST(Twist, RevoluteExpMatchesGeneralExp) {
  std::mt19937 rng(7);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d w = randomUnit(rng), q = randomUnit(rng) * 0.5;
    const double th = 0.1 * k - 2.0;
    EXPECT_TRUE(expRevolute(w, q, th).isApprox(expSE3(Twist::revolute(w, q) * th), 1e-12));
    // The axis point is fixed.
    EXPECT_LT((expRevolute(w, q, th) * q - q).norm(), 1e-12);
  }
}

TEST(Euler, RecoversTaitBryanAnglesForBothHandedness) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX(), Y = Eigen::Vector3d::UnitY(), Z = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d sets[][3] = {{X, Y, Z}, {Z, X, Y}, {Z, -X, -Y}, {-X, Z, -Y}, {Y, X, Z}};
  for (const auto& a : sets) {
    for (int k = 0; k < 30; ++k) {
      const Eigen::Vector3d t(u(rng), u(rng), u(rng));
      const Eigen::Matrix3d R = expSO3(a[0] * t[0]) * expSO3(a[1] * t[1]) * expSO3(a[2] * t[2]);
      EXPECT_TRUE(eulerFromRotation(R, a[0], a[1], a[2]).isApprox(t, 1e-9));
    }
  }
}

class ModelTest : public ::testing::TestWithParam<std::tuple<DofSet, RestPose>> {
 protected:
  KinematicModel model() const {
    SkeletonOptions o;
    o.pose = std::get<1>(GetParam());
    return KinematicModel(Skeleton::hanim(o), std::get<0>(GetParam()));
  }
  static Pose randomPose(const KinematicModel& m, std::mt19937& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Pose p = m.zeroPose();
    for (int i = 0; i < m.numAngles(); ++i) {
      const auto& d = m.dofs()[static_cast<size_t>(i)];
      p.angles[i] = d.lower + (d.upper - d.lower) * u(rng);
    }
    p.root = randomSE3(rng);
    return p;
  }
};

TEST_P(ModelTest, DofCountsAndNames) {
  const KinematicModel m = model();
  const bool paper = std::get<0>(GetParam()) == DofSet::kPaper21;
  EXPECT_EQ(m.numParams(), paper ? 21 : 41);
  for (const char* n : {"vl5.flexion", "vl5.lateral", "vl5.rotation", "l_shoulder.abduction",
                        "l_shoulder.flexion", "r_elbow.flexion", "l_hip.flexion", "r_hip.abduction",
                        "l_knee.flexion"}) {
    EXPECT_TRUE(m.dofIndex(n).has_value()) << n;
  }
  EXPECT_EQ(m.dofIndex("l_wrist.flexion").has_value(), !paper);
  EXPECT_EQ(m.dofIndex("vc4.rotation").has_value(), !paper);
  for (const auto& d : m.dofs()) {
    EXPECT_NEAR(d.axis.norm(), 1.0, 1e-12);
    EXPECT_LT(d.lower, d.upper);
    EXPECT_LE(d.lower, 1e-12) << d.name;  // the rest pose is anatomically possible
    EXPECT_GE(d.upper, -1e-12) << d.name;
  }
}

TEST_P(ModelTest, ZeroPoseIsTheRestSkeleton) {
  const KinematicModel m = model();
  const FkResult fk = forwardKinematics(m, m.zeroPose());
  for (int j = 0; j < m.skeleton().size(); ++j) {
    EXPECT_TRUE(fk.world_T_segment[static_cast<size_t>(j)].isApprox(SE3::identity(), 1e-15));
    EXPECT_TRUE(fk.jointPosition(m, j).isApprox(m.skeleton().joint(j).center));
  }
  for (int s = 0; s < static_cast<int>(m.skeleton().sites().size()); ++s) {
    EXPECT_TRUE(fk.sitePosition(m, s).isApprox(m.skeleton().sites()[static_cast<size_t>(s)].position));
  }
}

TEST_P(ModelTest, RootTransformMovesTheWholeBody) {
  const KinematicModel m = model();
  std::mt19937 rng(9);
  Pose p = m.zeroPose();
  p.root = randomSE3(rng);
  const FkResult fk = forwardKinematics(m, p);
  for (int j = 0; j < m.skeleton().size(); ++j) {
    EXPECT_TRUE(fk.jointPosition(m, j).isApprox(p.root * m.skeleton().joint(j).center, 1e-12));
  }
  Pose q = m.zeroPose();
  m.setRootPlacement(&q, expSO3(Eigen::Vector3d(0, 0.5, 0)), Eigen::Vector3d(1, 0.9, 2));
  EXPECT_TRUE(m.rootPosition(q).isApprox(Eigen::Vector3d(1, 0.9, 2)));
}

TEST_P(ModelTest, AnalyticJacobianMatchesCentralDifferences) {
  const KinematicModel m = model();
  std::mt19937 rng(10);
  std::uniform_real_distribution<double> off(-0.1, 0.1);
  const double h = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const Pose p = randomPose(m, rng);
    const FkResult fk = forwardKinematics(m, p);
    for (int k = 0; k < m.skeleton().size(); ++k) {
      // A point on segment k: its joint centre plus an offset, in current world coordinates.
      const Eigen::Vector3d x = fk.jointPosition(m, k) + Eigen::Vector3d(off(rng), off(rng), off(rng));
      const Eigen::Vector3d xo = fk.world_T_segment[static_cast<size_t>(k)].inverse() * x;
      const Eigen::MatrixXd J = pointJacobian(m, fk, k, x);
      Eigen::MatrixXd N(3, m.numParams());
      for (int c = 0; c < m.numParams(); ++c) {
        Eigen::VectorXd phi = Eigen::VectorXd::Zero(m.numParams());
        phi[c] = h;
        const Pose pp = m.applyUpdate(p, phi, false), pm = m.applyUpdate(p, -phi, false);
        const Eigen::Vector3d xp = forwardKinematics(m, pp).world_T_segment[static_cast<size_t>(k)] * xo;
        const Eigen::Vector3d xm = forwardKinematics(m, pm).world_T_segment[static_cast<size_t>(k)] * xo;
        N.col(c) = (xp - xm) / (2 * h);
      }
      EXPECT_LT((J - N).cwiseAbs().maxCoeff(), 1e-7) << "segment " << m.skeleton().joint(k).name;
    }
  }
}

TEST_P(ModelTest, LocalRotationsRoundTrip) {
  const KinematicModel m = model();
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Pose p = randomPose(m, rng);
    const auto local = m.localRotationsByName(p);
    EXPECT_TRUE(local.at("HumanoidRoot").isApprox(p.root.R));
    const Pose q = m.poseFromLocalRotations(p.root, local);
    const FkResult a = forwardKinematics(m, p), b = forwardKinematics(m, q);
    for (int j = 0; j < m.skeleton().size(); ++j) {
      EXPECT_LT((a.jointPosition(m, j) - b.jointPosition(m, j)).norm(), 1e-9) << m.skeleton().joint(j).name;
    }
    // World rotation of a segment = parent's world rotation * local rotation.
    const auto lv = m.localRotations(p);
    for (int j = 1; j < m.skeleton().size(); ++j) {
      const int par = m.skeleton().joint(j).parent;
      EXPECT_TRUE(a.world_T_segment[static_cast<size_t>(j)].R.isApprox(
          a.world_T_segment[static_cast<size_t>(par)].R * lv[static_cast<size_t>(j)], 1e-12));
    }
  }
}

TEST_P(ModelTest, LimitsClamp) {
  const KinematicModel m = model();
  Pose p = m.zeroPose();
  EXPECT_TRUE(m.withinLimits(p));
  EXPECT_FALSE(m.clamp(&p));
  for (int i = 0; i < m.numAngles(); ++i) p.angles[i] = (i % 2 ? 10.0 : -10.0);
  EXPECT_FALSE(m.withinLimits(p));
  EXPECT_TRUE(m.clamp(&p));
  EXPECT_TRUE(m.withinLimits(p));
  for (int i = 0; i < m.numAngles(); ++i) {
    const auto& d = m.dofs()[static_cast<size_t>(i)];
    EXPECT_EQ(p.angles[i], i % 2 ? d.upper : d.lower);
  }
  // The knee does not bend forwards; the elbow does not bend beyond 150 degrees.
  Pose q = m.zeroPose();
  ASSERT_TRUE(m.setAnatomical(&q, "l_knee.flexion", -1.0));
  ASSERT_TRUE(m.setAnatomical(&q, "r_elbow.flexion", 3.0));
  m.clamp(&q);
  EXPECT_NEAR(*m.anatomical(q, "l_knee.flexion"), -5.0 * M_PI / 180, 1e-12);
  EXPECT_NEAR(*m.anatomical(q, "r_elbow.flexion"), 150.0 * M_PI / 180, 1e-12);
  // A big update is clamped by applyUpdate.
  Eigen::VectorXd phi = Eigen::VectorXd::Constant(m.numParams(), 5.0);
  phi.head<6>().setZero();
  EXPECT_TRUE(m.withinLimits(m.applyUpdate(m.zeroPose(), phi)));
}

TEST_P(ModelTest, AnatomicalSignConventions) {
  const KinematicModel m = model();
  const Skeleton& s = m.skeleton();
  auto pos = [&](const Pose& p, const char* n) { return forwardKinematics(m, p).jointPosition(m, *s.indexOf(n)); };
  const Pose zero = m.zeroPose();
  Pose p = zero;
  m.setAnatomical(&p, "l_shoulder.flexion", M_PI / 2);  // arm forward
  m.setAnatomical(&p, "r_shoulder.abduction", M_PI / 2);  // arm sideways, horizontal
  m.setAnatomical(&p, "l_knee.flexion", M_PI / 2);     // shank backwards
  m.setAnatomical(&p, "vl5.flexion", 0.3);             // bow forwards
  const Eigen::Vector3d ls = pos(p, "l_shoulder");
  EXPECT_GT(pos(p, "l_wrist").z() - ls.z(), 0.4);
  EXPECT_LT(pos(p, "r_wrist").x() - pos(p, "r_shoulder").x(), -0.4);
  EXPECT_NEAR(pos(p, "r_wrist").y(), pos(p, "r_shoulder").y(), 0.02);
  EXPECT_LT(pos(p, "l_ankle").z() - pos(p, "l_knee").z(), -0.3);
  EXPECT_GT(pos(p, "skullbase").z(), pos(zero, "skullbase").z() + 0.1);
}

INSTANTIATE_TEST_SUITE_P(Body, ModelTest,
                         ::testing::Combine(::testing::Values(DofSet::kPaper21, DofSet::kFull),
                                            ::testing::Values(RestPose::kCapture, RestPose::kNeutral)),
                         [](const auto& info) {
                           return std::string(std::get<0>(info.param) == DofSet::kPaper21 ? "Paper21" : "Full") +
                                  (std::get<1>(info.param) == RestPose::kCapture ? "Capture" : "Neutral");
                         });

TEST(Model, CaptureRestOffsetsAreTheCaptureAngles) {
  const KinematicModel m(Skeleton::capture(), DofSet::kPaper21);
  const auto& d = m.dofs()[static_cast<size_t>(*m.dofIndex("l_shoulder.abduction"))];
  EXPECT_NEAR(d.restOffset * 180 / M_PI, 40.0, 1e-9);
  EXPECT_NEAR(m.dofs()[static_cast<size_t>(*m.dofIndex("r_shoulder.abduction"))].restOffset * 180 / M_PI, 40.0, 1e-9);
  EXPECT_NEAR(m.dofs()[static_cast<size_t>(*m.dofIndex("l_hip.abduction"))].restOffset * 180 / M_PI, 8.0, 1e-9);
  EXPECT_NEAR(m.dofs()[static_cast<size_t>(*m.dofIndex("l_elbow.flexion"))].restOffset, 0.0, 1e-12);
  EXPECT_NEAR(*m.anatomical(m.zeroPose(), "l_shoulder.abduction") * 180 / M_PI, 40.0, 1e-9);
}

TEST(Model, PoseVectorRoundTrip) {
  const KinematicModel m(Skeleton::capture(), DofSet::kFull);
  std::mt19937 rng(12);
  Pose p = m.zeroPose();
  p.root = randomSE3(rng);
  for (int i = 0; i < m.numAngles(); ++i) p.angles[i] = 0.01 * i;
  const Pose q = Pose::fromVector(p.toVector());
  EXPECT_TRUE(q.root.isApprox(p.root, 1e-9));
  EXPECT_TRUE(q.angles.isApprox(p.angles));
}

}  // namespace
}  // namespace modelcap
