// The measures of one closed-loop run (Eq. 24 error, torque use of Eqs. 22-23, command steps,
// joint position limits), compiled: dlcc.simulation.metrics.compute_metrics is its Python twin.
//
// Every number is the twin's to the last bit (the tests compare them on random runs with ties,
// infinities and NaN, and on simulated ones):
// - an elementwise value follows numpy's order of operations: e = sqrt((dx^2 + dy^2) + dz^2)
//   with d = desired - actual (np.linalg.norm along a row of three), the torque use of
//   MotorLimits.usage step by step, the position excess maximum(maximum(q - q_max, q_min - q),
//   0) with numpy.maximum's rule (a NaN on either side wins; on a tie the second operand);
// - a maximum over time propagates NaN (numpy's max); the (sample, joint) of the largest value
//   is np.argmax's over the (N, dof) array: the first in time order, then joint order, and the
//   first NaN where there is one;
// - the RMS error sums e^2 in numpy's pairwise order (pairwise_sum of numpy's add.reduce:
//   blocks of at most 128 on eight accumulators), then divides by N: np.mean exactly.
// None of the reduced values can be -0.0 (an absolute value, a norm, a maximum with +0, a use
// ratio whose zero is written +0), so the sign of zero in numpy's SIMD maxima does not arise.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <vector>

#include "motor_limits.hpp"

namespace dlcc {

// The arrays of one run, row-major: samples rows of dof (or 3) values.
struct RunArrays {
  std::ptrdiff_t samples = 0, dof = 0;
  const double* t = nullptr;             // (samples,) s
  const double* q = nullptr;             // actual joint positions, rad
  const double* q_desired = nullptr;     // reference joint positions, rad
  const double* qd = nullptr;            // actual joint speeds, rad/s
  const double* tau_command = nullptr;   // commanded torques, N m
  const double* tool = nullptr;          // (samples, 3) actual tool point, m
  const double* tool_desired = nullptr;  // (samples, 3) desired tool point, m
  const double* stall_torque = nullptr;  // (dof,) Us, N m
  const double* slope = nullptr;         // (dof,) Us / ws, N m s/rad
  const double* q_min = nullptr;         // (dof,) rad, or null: position limits not checked
  const double* q_max = nullptr;
};

// The largest of a (samples, dof) array seen row by row: per-joint maxima (NaN-propagating)
// and the (sample, joint) np.argmax names.
struct Largest {
  std::vector<double> per_joint;
  std::ptrdiff_t sample = 0, joint = 0;

  // Values are offered in row-major order: (sample, joint) = (0, 0), (0, 1), ...
  void offer(std::ptrdiff_t k, std::ptrdiff_t j, double value) {
    if (k == 0) {
      per_joint.push_back(value);
    } else if (!(std::isnan(per_joint[j]) || per_joint[j] >= value)) {
      per_joint[j] = value;  // larger, or the first NaN of this joint
    }
    if (k == 0 && j == 0) {
      best_ = value;
    } else if (!std::isnan(best_) && (std::isnan(value) || value > best_)) {
      best_ = value, sample = k, joint = j;
    }
  }

 private:
  double best_ = 0.0;
};

struct RunMetrics {
  double max_error = 0.0, max_error_time = 0.0, final_error = 0.0, rms_error = 0.0;  // m, s
  std::vector<double> max_joint_error, final_joint_error;  // rad
  Largest torque_use;                 // the use ratio's maxima and where the largest is
  std::ptrdiff_t beyond_samples = 0;  // samples with at least one joint beyond its bound
  std::vector<bool> beyond_joints;    // per joint: beyond its bound at some sample
  double dt = 0.0;                    // t[1] - t[0] (0 for one sample), s
  std::vector<double> max_command_step;  // N m
  bool position_checked = false;
  Largest position_excess;  // rad
};

// numpy's pairwise summation of n values (pairwise_sum in numpy's loops_utils.h.src).
inline double pairwise_sum(const double* a, std::ptrdiff_t n) {
  if (n < 8) {
    double sum = 0.0;
    for (std::ptrdiff_t i = 0; i < n; ++i) sum += a[i];
    return sum;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    std::ptrdiff_t i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    double sum = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) sum += a[i];
    return sum;
  }
  std::ptrdiff_t half = n / 2;
  half -= half % 8;
  return pairwise_sum(a, half) + pairwise_sum(a + half, n - half);
}

// numpy.maximum of two values: a NaN on either side wins; on a tie, b.
inline double numpy_maximum(double a, double b) { return (a > b || std::isnan(a)) ? a : b; }

// MotorLimits.usage of one command: tau over the bound on its side at speed w; infinite where
// that bound is zero or of the wrong sign, or where a command outside the band would not
// exceed 1; a zero command is zero use.
inline double torque_use(double tau, double stall_torque, double slope, double speed) {
  const auto [low, high] = motor_bounds(stall_torque, slope, speed);
  const double bound = tau >= 0.0 ? high : low;
  const double sign = tau > 0.0 ? 1.0 : tau < 0.0 ? -1.0 : tau == 0.0 ? 0.0 : tau;
  double ratio = bound * sign > 0.0 ? tau / bound : std::numeric_limits<double>::infinity();
  if (tau == 0.0) ratio = 0.0;
  if ((tau > high || tau < low) && ratio <= 1.0) ratio = std::numeric_limits<double>::infinity();
  return ratio;
}

// All measures of one run (at least one sample and one joint).
inline RunMetrics measure_run(const RunArrays& run) {
  const std::ptrdiff_t n = run.samples, dof = run.dof;
  if (n < 1 || dof < 1) throw std::invalid_argument("metrics: need at least one sample and joint");
  RunMetrics out;

  // Eq. 24: e = ||p_d - p||, its largest (first in time; the first NaN), last and RMS.
  std::vector<double> squares(static_cast<size_t>(n));
  std::ptrdiff_t worst = 0;
  double worst_error = 0.0;
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const double* p = run.tool + 3 * k;
    const double* p_d = run.tool_desired + 3 * k;
    const double dx = p_d[0] - p[0], dy = p_d[1] - p[1], dz = p_d[2] - p[2];
    const double square = (dx * dx + dy * dy) + dz * dz;
    const double error = std::sqrt(square);
    if (k == 0 || (!std::isnan(worst_error) && (std::isnan(error) || error > worst_error)))
      worst = k, worst_error = error;
    out.final_error = error;
    squares[static_cast<size_t>(k)] = error * error;  // error**2, as np.mean(error**2) sums
  }
  out.max_error = worst_error;
  out.max_error_time = run.t[worst];
  out.rms_error = std::sqrt(pairwise_sum(squares.data(), n) / static_cast<double>(n));

  // Joint errors |q - q_d|, torque use, command steps, position excess: one pass, row-major.
  out.max_joint_error.assign(static_cast<size_t>(dof), 0.0);
  out.final_joint_error.assign(static_cast<size_t>(dof), 0.0);
  out.beyond_joints.assign(static_cast<size_t>(dof), false);
  out.max_command_step.assign(static_cast<size_t>(dof), 0.0);
  out.position_checked = run.q_min != nullptr && run.q_max != nullptr;
  out.torque_use.per_joint.reserve(static_cast<size_t>(dof));
  out.position_excess.per_joint.reserve(static_cast<size_t>(dof));
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const std::ptrdiff_t row = k * dof;
    bool beyond = false;
    for (std::ptrdiff_t j = 0; j < dof; ++j) {
      const size_t jj = static_cast<size_t>(j);
      const double q = run.q[row + j];
      const double joint_error = std::fabs(q - run.q_desired[row + j]);
      double& largest_error = out.max_joint_error[jj];
      if (k == 0 || !(std::isnan(largest_error) || largest_error >= joint_error))
        largest_error = joint_error;
      if (k == n - 1) out.final_joint_error[jj] = joint_error;

      const double tau = run.tau_command[row + j];
      const double use = torque_use(tau, run.stall_torque[j], run.slope[j], run.qd[row + j]);
      out.torque_use.offer(k, j, use);
      if (use > 1.0) beyond = true, out.beyond_joints[jj] = true;  // a NaN is not beyond

      if (k > 0) {
        const double step = std::fabs(tau - run.tau_command[row - dof + j]);
        double& largest_step = out.max_command_step[jj];
        if (k == 1 || !(std::isnan(largest_step) || largest_step >= step)) largest_step = step;
      }

      if (out.position_checked) {
        const double above = numpy_maximum(q - run.q_max[j], run.q_min[j] - q);
        out.position_excess.offer(k, j, numpy_maximum(above, 0.0));
      }
    }
    if (beyond) ++out.beyond_samples;
  }
  out.dt = n > 1 ? run.t[1] - run.t[0] : 0.0;
  return out;
}

}  // namespace dlcc
