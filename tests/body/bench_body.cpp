// Forward kinematics plus the full point Jacobian (eq. 14) of the 21-DOF model against FK alone.
#include <benchmark/benchmark.h>

#include <random>

#include "bench_support.hpp"
#include "modelcap/body/kinematics.hpp"

namespace {

using namespace modelcap;

struct Fixture {
  KinematicModel model;
  Pose pose;
  std::vector<std::pair<int, Eigen::Vector3d>> points;  // (segment, rest point): joints and sites
  explicit Fixture(DofSet set) : model(Skeleton::capture(), set), pose(model.zeroPose()) {
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < model.numAngles(); ++i) {
      const auto& d = model.dofs()[static_cast<size_t>(i)];
      pose.angles[i] = d.lower + (d.upper - d.lower) * u(rng);
    }
    pose.root = expSE3(Twist(Eigen::Vector3d(0.1, 0.0, 0.3), Eigen::Vector3d(0.0, 0.7, 0.1)));
    const Skeleton& s = model.skeleton();
    for (int j = 0; j < s.size(); ++j) points.emplace_back(j, s.joint(j).center);
    for (const auto& site : s.sites()) points.emplace_back(site.joint, site.position);
  }
};

void fkOnly(benchmark::State& state, DofSet set) {
  Fixture fx(set);
  FkResult fk;
  for (auto _ : state) {
    forwardKinematics(fx.model, fx.pose, &fk, false);
    benchmark::DoNotOptimize(fk.world_T_segment.data());
  }
}

void fkJacobian(benchmark::State& state, DofSet set) {
  Fixture fx(set);
  FkResult fk;
  const int n = static_cast<int>(fx.points.size());
  Eigen::MatrixXd J(3 * n, fx.model.numParams());
  for (auto _ : state) {
    forwardKinematics(fx.model, fx.pose, &fk, true);
    for (int p = 0; p < n; ++p) {
      const auto& [seg, rest] = fx.points[static_cast<size_t>(p)];
      const Eigen::Vector3d x = fk.world_T_segment[static_cast<size_t>(seg)] * rest;
      pointJacobian(fx.model, fk, seg, x, J.middleRows(3 * p, 3));
    }
    benchmark::DoNotOptimize(J.data());
  }
  state.counters["points"] = n;
}

BENCHMARK_CAPTURE(fkOnly, paper21, DofSet::kPaper21)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fkJacobian, paper21, DofSet::kPaper21)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fkOnly, full41, DofSet::kFull)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fkJacobian, full41, DofSet::kFull)->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  addRatio({"21-DOF FK + Jacobian (24 points)", "fkJacobian/paper21", "fkOnly/paper21", "real_time", false, 5.0});
  addRatio({"41-DOF FK + Jacobian (24 points)", "fkJacobian/full41", "fkOnly/full41", "real_time", false, 5.0});
  return modelcap::bench::runAndReport(argc, argv, "body kinematics");
}
