// The continuous algebraic Riccati equation A^T P + P A - P B R^-1 B^T P + Q = 0 for the SDRE
// law (control_law.hpp): its stabilising solution by Newton-Kleinman iterations (Kleinman
// 1968) in correction form, each a Lyapunov equation solved by Bartels-Stewart on Eigen's
// complex Schur form, warm-started from a previous solution; started cold (or where the warm
// start fails) from the matrix sign function of the Hamiltonian (Roberts 1971; Byers 1987,
// determinant scaling), which Newton then refines to the equation's round-off. A
// RiccatiWorkspace carried from solve to solve (the SDRE law's, from sample to sample) keeps
// the last Schur form: while it still contracts the residual fast, the next steps reuse it
// (chord steps: no new Schur form), so a warm-started solve mostly costs no Schur form at all.
// The Python twin solves the same equation with scipy's Schur method: both agree to the
// solvers' precision, not bit for bit.
#pragma once

#include <cmath>
#include <complex>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>

namespace dlcc {

using Matrix = Eigen::MatrixXd;

// The Lyapunov equation F^T X + X F + W = 0 (W symmetric) for one F, factored once
// (F = U T U^H, T upper triangular) and solved for any number of W.
class LyapunovFactor {
 public:
  // Factors F; false (and nothing factored) unless F is finite and Hurwitz (the equation has
  // a unique solution, and F is a stabilising closed loop).
  bool factor(const Matrix& f) {
    factored_ = false;
    if (!f.allFinite()) return false;
    schur_.compute(f);
    if (schur_.info() != Eigen::Success) return false;
    factored_ = (schur_.matrixT().diagonal().real().array() < 0.0).all();
    return factored_;
  }
  bool factored() const { return factored_; }
  Eigen::Index size() const { return factored_ ? schur_.matrixT().rows() : 0; }
  void clear() { factored_ = false; }

  // X (symmetric) for W and the factored F.
  void solve(const Matrix& w, Matrix& x) {
    const Eigen::MatrixXcd& t = schur_.matrixT();
    const Eigen::MatrixXcd& u = schur_.matrixU();
    const Eigen::Index n = t.rows();
    // T^H Y + Y T = -U^H W U; Y is Hermitian: its upper triangle row by row, mirrored.
    work_ = w.cast<Complex>();
    product_.noalias() = work_ * u;
    rhs_.noalias() = u.adjoint() * product_;
    y_.resize(n, n);
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index j = i; j < n; ++j) {
        Complex value = -rhs_(i, j);
        for (Eigen::Index k = 0; k < i; ++k) value -= std::conj(t(k, i)) * y_(k, j);
        for (Eigen::Index k = 0; k < j; ++k) value -= y_(i, k) * t(k, j);
        y_(i, j) = value / (std::conj(t(i, i)) + t(j, j));
        if (j != i) y_(j, i) = std::conj(y_(i, j));
      }
    product_.noalias() = u * y_;
    work_.noalias() = product_ * u.adjoint();
    x = work_.real();
    x = 0.5 * (x + x.transpose()).eval();
  }

 private:
  using Complex = std::complex<double>;
  Eigen::ComplexSchur<Matrix> schur_;
  Eigen::MatrixXcd work_, product_, rhs_, y_;
  bool factored_ = false;
};

// X solving F^T X + X F + W = 0 (W symmetric; F Hurwitz for a unique solution), symmetrised.
inline Matrix solve_lyapunov(const Matrix& f, const Matrix& w) {
  LyapunovFactor lyapunov;
  if (!lyapunov.factor(f))
    throw std::invalid_argument("lyapunov: F is not Hurwitz (or not finite)");
  Matrix x;
  lyapunov.solve(w, x);
  return x;
}

// P from the matrix sign function of H = [[A, -G], [-Q, -A^T]], G = B R^-1 B^T.
inline Matrix riccati_sign(const Matrix& a, const Matrix& g, const Matrix& q) {
  const Eigen::Index n = a.rows();
  Matrix z(2 * n, 2 * n);
  z << a, -g, -q, -a.transpose();
  for (int iteration = 0; iteration < 100; ++iteration) {
    Eigen::PartialPivLU<Matrix> lu(z);
    const double scale = std::pow(std::abs(lu.determinant()), -1.0 / (2.0 * n));
    const double c = std::isfinite(scale) && scale > 0.0 ? scale : 1.0;
    const Matrix next = 0.5 * (c * z + lu.inverse() / c);
    const double change = (next - z).norm();
    z = next;
    if (change <= 1e-13 * z.norm()) break;
  }
  // [W12; W22 + I] P = -[W11 + I; W21], W = sign(H): least squares (2n equations).
  Matrix lhs(2 * n, n), rhs(2 * n, n);
  lhs << z.topRightCorner(n, n), z.bottomRightCorner(n, n) + Matrix::Identity(n, n);
  rhs << z.topLeftCorner(n, n) + Matrix::Identity(n, n), z.bottomLeftCorner(n, n);
  const Matrix p = lhs.colPivHouseholderQr().solve(-rhs);
  return 0.5 * (p + p.transpose());
}

// What solve_riccati keeps from one solve to the next (the last Schur form; the matrices it
// works in, so that a solve allocates nothing once sized).
struct RiccatiWorkspace {
  LyapunovFactor lyapunov;
  Matrix r_inv_bt, gain, pb, ap, pgp, residual, closed_loop, step, next;
};

// The stabilising solution of the CARE. `warm`: a previous solution to start Newton from
// (empty: start from the sign function); `work`: carried between solves (see the top).
// Throws if no stabilising solution is found.
//
// Convergence: P is accepted when its relative residual |A^T P + P A - P G P + Q|_F over
// (2 |A^T P|_F + |P G P|_F + |Q|_F) is at most 1e-13 (round-off alone leaves 0.5e-14 to
// 1.2e-14 on the SDRE's 12 x 12 problems; tests/test_laws.py asks 1e-10), or, where round-off
// stops a Newton step (fresh Schur form) from halving it, at most 1e-10; a warm start
// already within 1e-13 is taken as it is (no step). A step X solves
// F^T X + X F + Res(P) = 0, F = A - G P: a Newton step on a Schur form of the current F, a
// chord step on a kept one (of an earlier F); a chord step that does not cut the residual
// 10-fold drops the kept form (the next step is Newton's). An accepted P must be positive
// definite (Cholesky): with (A, B) stabilisable and (Q, A) detectable the positive
// semidefinite solution is the stabilising one, which the laws' weights ensure (Q's position
// block nonsingular, checked by the Python side); else its closed loop's eigenvalues decide.
inline Matrix solve_riccati(const Matrix& a, const Matrix& b, const Matrix& q, const Matrix& r,
                            const Matrix& warm, RiccatiWorkspace& work) {
  constexpr double tolerance = 1e-13, round_off_limit = 1e-10;
  const Eigen::LLT<Matrix> r_factor(r);
  if (r_factor.info() != Eigen::Success)
    throw std::invalid_argument("riccati: R is not positive definite");
  work.r_inv_bt = r_factor.solve(b.transpose());  // R^-1 B^T
  const double q_norm = q.norm();
  // Res(P) into work.residual (and F = A - G P into work.closed_loop); its relative size.
  auto residual = [&](const Matrix& p) {
    work.gain.noalias() = work.r_inv_bt * p;  // K = R^-1 B^T P
    work.pb.noalias() = p * b;
    work.pgp.noalias() = work.pb * work.gain;
    work.ap.noalias() = a.transpose() * p;
    work.residual = work.ap + work.ap.transpose() - work.pgp + q;
    work.closed_loop = a;
    work.closed_loop.noalias() -= b * work.gain;
    const double size = 2.0 * work.ap.norm() + work.pgp.norm() + q_norm;
    const double relative = work.residual.norm() / size;
    return std::isfinite(relative) ? relative : INFINITY;
  };
  auto stabilising = [&](const Matrix& p) {
    if (Eigen::LLT<Matrix>(p).info() == Eigen::Success) return true;
    const Eigen::VectorXcd poles = (a - b * (work.r_inv_bt * p)).eigenvalues();
    return (poles.real().array() < 0.0).all();
  };
  // P refined from `start` to the criterion above; empty if that fails.
  auto refine = [&](const Matrix& start) -> Matrix {
    if (work.lyapunov.size() != a.rows()) work.lyapunov.clear();
    Matrix p = start;
    double relative = residual(p);
    for (int iteration = 0; iteration < 50 && relative > tolerance; ++iteration) {
      const bool newton = !work.lyapunov.factored();
      if (newton && !work.lyapunov.factor(work.closed_loop))
        return Matrix();  // P's closed loop is not stable: not a start for Kleinman
      work.lyapunov.solve(work.residual, work.step);
      work.next = p + work.step;
      const double next_relative = residual(work.next);
      if (!newton && !(next_relative <= 0.1 * relative)) {
        work.lyapunov.clear();  // the kept Schur form is too far from this F
        if (next_relative >= relative) {
          relative = residual(p);  // the step is dropped: back to P's residual and F
          continue;
        }
      }
      if (newton && !(next_relative <= 0.5 * relative)) {
        if (relative <= round_off_limit) break;  // round-off reached: P is the better one
        if (!std::isfinite(next_relative)) return Matrix();
      }
      p.swap(work.next);
      relative = next_relative;
    }
    if (!(relative <= round_off_limit)) return Matrix();
    return p;
  };
  if (warm.size() != 0) {
    Matrix p = refine(warm);
    if (p.size() != 0 && stabilising(p)) return p;
  }
  work.lyapunov.clear();
  const Matrix g = b * work.r_inv_bt;
  Matrix p = refine(riccati_sign(a, g, q));
  if (p.size() == 0 || !stabilising(p))
    throw std::runtime_error("riccati: no stabilising solution found (is (A, B) "
                             "stabilisable and (Q, A) detectable?)");
  return p;
}

// The same from a fresh workspace.
inline Matrix solve_riccati(const Matrix& a, const Matrix& b, const Matrix& q, const Matrix& r,
                            const Matrix& warm = Matrix()) {
  RiccatiWorkspace work;
  return solve_riccati(a, b, q, r, warm, work);
}

}  // namespace dlcc
