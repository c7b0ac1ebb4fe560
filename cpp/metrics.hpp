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

// The maximum of one column (a joint's history) as numpy's max gives it: NaN where the column
// holds one. One dependent max per value (no index kept: see first_sample).
struct ColumnMax {
  double largest = -std::numeric_limits<double>::infinity();  // ignoring NaN
  bool nan = false;

  void offer(double value) {
    largest = value > largest ? value : largest;
    nan |= std::isnan(value);
  }
  double maximum() const { return nan ? std::numeric_limits<double>::quiet_NaN() : largest; }
};

template <class Value>
ColumnMax column_max(std::ptrdiff_t begin, std::ptrdiff_t end, Value value) {
  ColumnMax out;
  for (std::ptrdiff_t k = begin; k < end; ++k) out.offer(value(k));
  return out;
}

// The first k in [0, end) whose value(k) is `target` (a NaN where target is NaN; end if none).
template <class Value>
std::ptrdiff_t first_sample(std::ptrdiff_t end, Value value, double target) {
  const bool nan = std::isnan(target);
  for (std::ptrdiff_t k = 0; k < end; ++k) {
    const double v = value(k);
    if (nan ? std::isnan(v) : v == target) return k;
  }
  return end;
}

// The largest of a (samples, dof) array value(k, j), from its columns' maxima: per-joint
// maxima and the (sample, joint) np.argmax of the array names, the first in time order (then
// joint order) of the largest value, or of the NaNs where there are any. Only the columns that
// hold it are searched again for its first sample.
struct Largest {
  std::vector<double> per_joint;
  std::ptrdiff_t sample = 0, joint = 0;

  Largest() = default;
  template <class Value>
  Largest(const std::vector<ColumnMax>& columns, std::ptrdiff_t samples, Value value) {
    double target = -std::numeric_limits<double>::infinity();
    for (const ColumnMax& c : columns) {
      per_joint.push_back(c.maximum());
      if (!std::isnan(target) && (std::isnan(per_joint.back()) || per_joint.back() > target))
        target = per_joint.back();
    }
    sample = samples;
    for (std::ptrdiff_t j = 0; j < static_cast<std::ptrdiff_t>(columns.size()); ++j) {
      const double m = per_joint[static_cast<size_t>(j)];
      if (!(std::isnan(target) ? std::isnan(m) : m == target)) continue;
      const std::ptrdiff_t k = first_sample(
          sample, [&](std::ptrdiff_t i) { return value(i, j); }, target);
      if (k < sample) sample = k, joint = j;  // earlier in time (ties: the lower joint)
    }
    if (sample == samples) sample = 0;  // only -inf: the first
  }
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
  constexpr double infinity = std::numeric_limits<double>::infinity();
  const auto [low, high] = motor_bounds(stall_torque, slope, speed);
  const double bound = tau >= 0.0 ? high : low;
  // bound * sign(tau) > 0, written without the product (exact: sign is +-1, else 0 or NaN,
  // which never compare > 0) and with bitwise operators, so no branch depends on the data.
  const bool same_side = ((tau > 0.0) & (bound > 0.0)) | ((tau < 0.0) & (bound < 0.0));
  double ratio = same_side ? tau / bound : infinity;
  ratio = tau == 0.0 ? 0.0 : ratio;
  return (((tau > high) | (tau < low)) & (ratio <= 1.0)) ? infinity : ratio;
}

// All measures of one run (at least one sample and one joint). Each measure is one loop over
// a joint's history (stride dof), its running maxima in registers (column_max; the first sample of the largest is searched for afterwards).
inline RunMetrics measure_run(const RunArrays& run) {
  const std::ptrdiff_t n = run.samples, dof = run.dof;
  if (n < 1 || dof < 1) throw std::invalid_argument("metrics: need at least one sample and joint");
  RunMetrics out;
  const size_t joints = static_cast<size_t>(dof);

  // Eq. 24: e = ||p_d - p||, its largest (first in time; the first NaN), last and RMS.
  const auto error_at = [&](std::ptrdiff_t k) {
    const double* p = run.tool + 3 * k;
    const double* p_d = run.tool_desired + 3 * k;
    const double dx = p_d[0] - p[0], dy = p_d[1] - p[1], dz = p_d[2] - p[2];
    return std::sqrt((dx * dx + dy * dy) + dz * dz);
  };
  std::vector<double> squares(static_cast<size_t>(n));
  const ColumnMax error = column_max(0, n, [&](std::ptrdiff_t k) {
    const double e = error_at(k);
    squares[static_cast<size_t>(k)] = e * e;  // error**2, as np.mean(error**2) sums
    return e;
  });
  const Largest worst({error}, n, [&](std::ptrdiff_t k, std::ptrdiff_t) { return error_at(k); });
  out.max_error = worst.per_joint[0];
  out.max_error_time = run.t[worst.sample];
  out.final_error = error_at(n - 1);
  out.rms_error = std::sqrt(pairwise_sum(squares.data(), n) / static_cast<double>(n));

  // Joint errors |q - q_d|: largest and last.
  for (std::ptrdiff_t j = 0; j < dof; ++j) {
    const auto joint_error = [&](std::ptrdiff_t k) {
      return std::fabs(run.q[k * dof + j] - run.q_desired[k * dof + j]);
    };
    out.max_joint_error.push_back(column_max(0, n, joint_error).maximum());
    out.final_joint_error.push_back(joint_error(n - 1));
  }

  // Torque use; a sample counts as saturated where some joint's use is beyond 1 (a NaN is
  // not beyond), a joint where its largest use but NaN is.
  const auto use_at = [&](std::ptrdiff_t k, std::ptrdiff_t j) {
    return torque_use(run.tau_command[k * dof + j], run.stall_torque[j], run.slope[j],
                      run.qd[k * dof + j]);
  };
  std::vector<unsigned char> beyond(static_cast<size_t>(n), 0);
  std::vector<ColumnMax> use(joints);
  for (std::ptrdiff_t j = 0; j < dof; ++j) {
    use[static_cast<size_t>(j)] = column_max(0, n, [&](std::ptrdiff_t k) {
      const double ratio = use_at(k, j);
      beyond[static_cast<size_t>(k)] |= static_cast<unsigned char>(ratio > 1.0);
      return ratio;
    });
    out.beyond_joints.push_back(use[static_cast<size_t>(j)].largest > 1.0);
  }
  out.torque_use = Largest(use, n, use_at);
  for (unsigned char over : beyond) out.beyond_samples += over;
  out.dt = n > 1 ? run.t[1] - run.t[0] : 0.0;

  // The largest sample-to-sample change of the command (0 for one sample).
  for (std::ptrdiff_t j = 0; j < dof; ++j) {
    const double* tau = run.tau_command + j;
    const ColumnMax c = column_max(1, n, [&](std::ptrdiff_t k) {
      return std::fabs(tau[k * dof] - tau[(k - 1) * dof]);
    });
    out.max_command_step.push_back(n > 1 ? c.maximum() : 0.0);
  }

  // Beyond the joint position limits: maximum(maximum(q - q_max, q_min - q), 0).
  out.position_checked = run.q_min != nullptr && run.q_max != nullptr;
  if (out.position_checked) {
    const auto excess_at = [&](std::ptrdiff_t k, std::ptrdiff_t j) {
      const double q = run.q[k * dof + j];
      return numpy_maximum(numpy_maximum(q - run.q_max[j], run.q_min[j] - q), 0.0);
    };
    std::vector<ColumnMax> excess(joints);
    for (std::ptrdiff_t j = 0; j < dof; ++j)
      excess[static_cast<size_t>(j)] =
          column_max(0, n, [&](std::ptrdiff_t k) { return excess_at(k, j); });
    out.position_excess = Largest(excess, n, excess_at);
  }
  return out;
}

}  // namespace dlcc
