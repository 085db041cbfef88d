// A field over the mesh's vertices that follows per-vertex estimates where there are some and
// is smooth across the edges: minimises
//   sum_v (x_v - t_v)^T W_v (x_v - t_v) + mu * sum_(u,v) edges |x_u - x_v|^2
// for D values per vertex (W_v symmetric positive semi-definite, D x D). The normal equations
// (W + mu L) x = W t are solved by conjugate gradients from `x` as given (a warm start).
#pragma once

#include <Eigen/Core>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <vector>

namespace modelcap::internal {

template <int D>
struct SmoothFieldProblem {
  using Vec = Eigen::Matrix<double, D, 1>;
  using Mat = Eigen::Matrix<double, D, D>;
  std::vector<Mat> weight;  // W_v
  std::vector<Vec> rhs;     // W_v t_v
};

// Returns the iterations used. `x` has one entry per vertex (its start, then the result).
template <int D>
int solveSmoothField(const std::vector<std::vector<int>>& neighbours,
                     const SmoothFieldProblem<D>& p, double mu, int maxIterations, double tolerance,
                     std::vector<Eigen::Matrix<double, D, 1>>* x) {
  const int n = static_cast<int>(neighbours.size());
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(static_cast<size_t>(n) * D * (D + 8));
  constexpr double kEpsilon = 1e-9;  // keeps vertices without estimates in reach of the solver
  for (int v = 0; v < n; ++v) {
    const auto& nb = neighbours[static_cast<size_t>(v)];
    const double deg = static_cast<double>(nb.size());
    for (int a = 0; a < D; ++a) {
      for (int b = 0; b < D; ++b) {
        double w = p.weight[static_cast<size_t>(v)](a, b);
        if (a == b) w += mu * deg + kEpsilon;
        if (w != 0) trip.emplace_back(D * v + a, D * v + b, w);
      }
      for (int u : nb) trip.emplace_back(D * v + a, D * u + a, -mu);
    }
  }
  Eigen::SparseMatrix<double> A(D * n, D * n);
  A.setFromTriplets(trip.begin(), trip.end());
  Eigen::VectorXd b(D * n), x0(D * n);
  for (int v = 0; v < n; ++v) {
    b.segment<D>(D * v) = p.rhs[static_cast<size_t>(v)];
    x0.segment<D>(D * v) = (*x)[static_cast<size_t>(v)];
  }
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg;
  cg.setMaxIterations(maxIterations);
  cg.setTolerance(tolerance);
  cg.compute(A);
  const Eigen::VectorXd sol = cg.solveWithGuess(b, x0);
  for (int v = 0; v < n; ++v) (*x)[static_cast<size_t>(v)] = sol.segment<D>(D * v);
  return static_cast<int>(cg.iterations());
}

}  // namespace modelcap::internal
