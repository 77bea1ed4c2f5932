// Pinocchio side of `cargo xtask bench`: the same quantities as the
// generated code, computed by Pinocchio's algorithms on the arm's model
// (loaded from its URDF by Pinocchio's Python parser, joints off the
// imported chain locked at zero, and saved in Pinocchio's binary format by
// `cargo xtask bench-prepare`; the wheel ships no urdfdom headers for the
// C++ parser), behind a small C interface that the bench crate calls in its
// interleaved rounds.
//
//   M     pinocchio::crba (upper triangle filled in by symmetry)
//   C     pinocchio::computeCoriolisMatrix
//   G     pinocchio::computeGeneralizedGravity
//   q̈     pinocchio::aba(q, v, u), in the LOCAL and the WORLD convention
//   Ṡ     −(Q − S B R⁻¹ Bᵀ S + S A + Aᵀ S) with A, B of eq. 7 from crba and
//         computeCoriolisMatrix, in fixed-size Eigen matrices (N = 6 or 7)
//
// Built by bench/build.rs only when `cargo xtask bench-prepare` found
// Pinocchio (the `pin` wheel of the venv) and Eigen.

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include <cstring>
#include <string>

namespace {

struct Arm {
  pinocchio::Model model;
  pinocchio::Data data;
  Arm(pinocchio::Model m) : model(std::move(m)), data(model) {}
};

template <int N>
void riccati_rhs_fixed(Arm& arm, const double* x, const double* s_packed, const double* q_diag,
                       const double* r_diag, double* out) {
  constexpr int S = 2 * N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  using MatS = Eigen::Matrix<double, S, S>;
  using MatSN = Eigen::Matrix<double, S, N>;
  Eigen::Map<const VecN> q(x), v(x + N);
  pinocchio::crba(arm.model, arm.data, q);
  arm.data.M.triangularView<Eigen::StrictlyLower>() =
      arm.data.M.transpose().triangularView<Eigen::StrictlyLower>();
  pinocchio::computeCoriolisMatrix(arm.model, arm.data, q, v);
  const MatN m = arm.data.M;
  const MatN c = arm.data.C;
  const MatN minv = m.llt().solve(MatN::Identity());
  MatS a = MatS::Zero();
  MatSN b = MatSN::Zero();
  a.template block<N, N>(0, N).setIdentity();
  a.template block<N, N>(N, N) = -minv * c;
  b.template block<N, N>(N, 0) = minv;
  MatS s;
  for (int i = 0, k = 0; i < S; ++i)
    for (int j = i; j < S; ++j, ++k) s(i, j) = s(j, i) = s_packed[k];
  Eigen::Matrix<double, N, N> rinv = Eigen::Matrix<double, N, 1>::Map(r_diag).cwiseInverse().asDiagonal();
  const MatSN sb = s * b;
  MatS f = -(sb * rinv * sb.transpose()) + s * a + a.transpose() * s;
  f.diagonal() += Eigen::Matrix<double, S, 1>::Map(q_diag);
  for (int i = 0, k = 0; i < S; ++i)
    for (int j = i; j < S; ++j, ++k) out[k] = -f(i, j);
}

}  // namespace

extern "C" {

// The model saved by bench-prepare (pinocchio.Model.saveToBinary); null
// when the file does not load.
void* bench_pin_load(const char* path) {
  try {
    pinocchio::Model model;
    model.loadFromBinary(std::string(path));
    return new Arm(std::move(model));
  } catch (...) {
    return nullptr;
  }
}

int bench_pin_nv(void* arm) { return static_cast<Arm*>(arm)->model.nv; }

void bench_pin_crba(void* p, const double* x, double* out) {
  Arm& arm = *static_cast<Arm*>(p);
  const int n = arm.model.nv;
  pinocchio::crba(arm.model, arm.data, Eigen::Map<const Eigen::VectorXd>(x, n));
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) out[i * n + j] = i <= j ? arm.data.M(i, j) : arm.data.M(j, i);
}

void bench_pin_coriolis(void* p, const double* x, double* out) {
  Arm& arm = *static_cast<Arm*>(p);
  const int n = arm.model.nv;
  pinocchio::computeCoriolisMatrix(arm.model, arm.data, Eigen::Map<const Eigen::VectorXd>(x, n),
                                   Eigen::Map<const Eigen::VectorXd>(x + n, n));
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) out[i * n + j] = arm.data.C(i, j);
}

void bench_pin_gravity(void* p, const double* x, double* out) {
  Arm& arm = *static_cast<Arm*>(p);
  const int n = arm.model.nv;
  pinocchio::computeGeneralizedGravity(arm.model, arm.data,
                                       Eigen::Map<const Eigen::VectorXd>(x, n));
  std::memcpy(out, arm.data.g.data(), sizeof(double) * n);
}

void bench_pin_aba(void* p, const double* x, const double* u, double* out) {
  Arm& arm = *static_cast<Arm*>(p);
  const int n = arm.model.nv;
  pinocchio::aba(arm.model, arm.data, Eigen::Map<const Eigen::VectorXd>(x, n),
                 Eigen::Map<const Eigen::VectorXd>(x + n, n), Eigen::Map<const Eigen::VectorXd>(u, n));
  std::memcpy(out, arm.data.ddq.data(), sizeof(double) * n);
}

void bench_pin_aba_world(void* p, const double* x, const double* u, double* out) {
  Arm& arm = *static_cast<Arm*>(p);
  const int n = arm.model.nv;
  pinocchio::aba(arm.model, arm.data, Eigen::Map<const Eigen::VectorXd>(x, n),
                 Eigen::Map<const Eigen::VectorXd>(x + n, n), Eigen::Map<const Eigen::VectorXd>(u, n),
                 pinocchio::Convention::WORLD);
  std::memcpy(out, arm.data.ddq.data(), sizeof(double) * n);
}

// 0 when the arm's size has no fixed-size instantiation.
int bench_pin_riccati_rhs(void* p, const double* x, const double* s, const double* q_diag,
                          const double* r_diag, double* out) {
  Arm& arm = *static_cast<Arm*>(p);
  switch (arm.model.nv) {
    case 6:
      riccati_rhs_fixed<6>(arm, x, s, q_diag, r_diag, out);
      return 1;
    case 7:
      riccati_rhs_fixed<7>(arm, x, s, q_diag, r_diag, out);
      return 1;
    default:
      return 0;
  }
}
}
