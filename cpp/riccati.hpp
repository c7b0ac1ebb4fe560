// The continuous algebraic Riccati equation A^T P + P A - P B R^-1 B^T P + Q = 0 for the SDRE
// law (control_law.hpp): its stabilising solution by Newton-Kleinman iterations (Kleinman
// 1968) in correction form, each a Lyapunov equation solved by Bartels-Stewart on Eigen's
// real Schur form, warm-started from a previous solution; started cold (or where the warm
// start fails) from the matrix sign function of the Hamiltonian (Roberts 1971; Byers 1987,
// determinant scaling), which Newton then refines to the equation's round-off. A
// RiccatiWorkspace carried from solve to solve (the SDRE law's, from sample to sample) keeps
// the last Schur form: while it still contracts the residual fast, the next steps reuse it
// (chord steps: no new Schur form), so a warm-started solve mostly costs no Schur form at all.
// The Python twin solves the same equation with scipy's Schur method: both agree to the
// solvers' precision, not bit for bit.
#pragma once

#include <cmath>
#include <stdexcept>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>

namespace dlcc {

using Matrix = Eigen::MatrixXd;

// The Lyapunov equation F^T X + X F + W = 0 (W symmetric) for one F, factored once by the
// real Schur form F = U T U^T (T quasi upper triangular: 1 x 1 blocks, and 2 x 2 ones for
// complex pairs) and solved for any number of W (Bartels-Stewart, block by block).
class LyapunovFactor {
 public:
  // Factors F; false (and nothing factored) unless F is finite and Hurwitz (the equation has
  // a unique solution, and F is a stabilising closed loop).
  bool factor(const Matrix& f) {
    factored_ = false;
    if (!f.allFinite()) return false;
    schur_.compute(f);
    if (schur_.info() != Eigen::Success) return false;
    const Matrix& t = schur_.matrixT();
    const Eigen::Index n = t.rows();
    blocks_.clear();
    for (Eigen::Index i = 0; i < n;) {
      const Eigen::Index size = i + 1 < n && t(i + 1, i) != 0.0 ? 2 : 1;
      // the block's eigenvalues' largest real part
      double real = t(i, i);
      if (size == 2) {
        const double mean = 0.5 * (t(i, i) + t(i + 1, i + 1));
        const double half = 0.5 * (t(i, i) - t(i + 1, i + 1));
        const double discriminant = half * half + t(i, i + 1) * t(i + 1, i);
        real = discriminant > 0.0 ? mean + std::sqrt(discriminant) : mean;
      }
      if (!(real < 0.0)) return false;
      blocks_.push_back({i, size});
      i += size;
    }
    factored_ = true;
    return true;
  }
  bool factored() const { return factored_; }
  Eigen::Index size() const { return factored_ ? schur_.matrixT().rows() : 0; }
  void clear() { factored_ = false; }

  // X (symmetric) for W and the factored F.
  void solve(const Matrix& w, Matrix& x) {
    const Matrix& t = schur_.matrixT();
    const Matrix& u = schur_.matrixU();
    const Eigen::Index n = t.rows();
    // T^T Y + Y T = C = -U^T W U, Y symmetric: its upper blocks row by row, each mirrored;
    // block (I, J) solves T_II^T Y_IJ + Y_IJ T_JJ = C_IJ - sum_K<I T_KI^T Y_KJ
    // - sum_K<J Y_IK T_KJ, at most 4 unknowns (Kronecker form).
    product_.noalias() = w * u;
    rhs_.noalias() = u.transpose() * product_;
    y_.resize(n, n);
    for (std::size_t bi = 0; bi < blocks_.size(); ++bi)
      for (std::size_t bj = bi; bj < blocks_.size(); ++bj) {
        const auto [i0, p] = blocks_[bi];
        const auto [j0, q] = blocks_[bj];
        Eigen::Matrix<double, 4, 4> kron = Eigen::Matrix<double, 4, 4>::Zero();
        Eigen::Matrix<double, 4, 1> value;
        for (Eigen::Index c = 0; c < q; ++c)
          for (Eigen::Index r = 0; r < p; ++r) {
            const Eigen::Index row = i0 + r, column = j0 + c, m = r + p * c;
            double sum = -rhs_(row, column);
            for (Eigen::Index k = 0; k < i0; ++k) sum -= t(k, row) * y_(k, column);
            for (Eigen::Index k = 0; k < j0; ++k) sum -= y_(row, k) * t(k, column);
            value[m] = sum;
            for (Eigen::Index r2 = 0; r2 < p; ++r2) kron(m, r2 + p * c) += t(i0 + r2, row);
            for (Eigen::Index c2 = 0; c2 < q; ++c2) kron(m, r + p * c2) += t(j0 + c2, column);
          }
        const Eigen::Index size = p * q;
        Eigen::Matrix<double, 4, 1> solution;
        if (size == 1) {
          solution[0] = value[0] / kron(0, 0);
        } else {
          solution.head(size) =
              kron.topLeftCorner(size, size).partialPivLu().solve(value.head(size));
        }
        for (Eigen::Index c = 0; c < q; ++c)
          for (Eigen::Index r = 0; r < p; ++r) {
            y_(i0 + r, j0 + c) = solution[r + p * c];
            y_(j0 + c, i0 + r) = solution[r + p * c];
          }
      }
    product_.noalias() = u * y_;
    x.noalias() = product_ * u.transpose();
    x = 0.5 * (x + x.transpose()).eval();
  }

 private:
  struct Block {
    Eigen::Index start, size;
  };
  Eigen::RealSchur<Matrix> schur_;
  std::vector<Block> blocks_;
  Matrix product_, rhs_, y_;
  bool factored_ = false;
};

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
// 1.2e-14 on the SDRE's 12 x 12 problems; tests/test_laws.py asks 1e-10), or at most 1e-10
// where round-off stops a Newton step from halving it; a warm start already within 1e-13 is
// taken as it is (no step). A step X solves F^T X + X F + Res(P) = 0, F = A - G P: a Newton
// step on a Schur form of the current F, or a chord step on the kept one (of an earlier F).
// A chord step that does not cut the residual 1000-fold drops the kept form (the next step is
// Newton's). On paper-ptp that is a new Schur form every 17 samples and 2.8 steps a sample
// (a 10-fold rule takes 6 steps a sample, 100-fold 3.8: both slower). An accepted P must be
// positive definite (Cholesky): with (A, B) stabilisable and (Q, A) detectable the positive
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
      if (!newton && !(next_relative <= 1e-3 * relative)) {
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
