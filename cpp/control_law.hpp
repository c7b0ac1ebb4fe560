// Control laws of the compiled closed loop: the command (N m) from the measured state.
//
// The C++ twins of dlcc.control.laws (see its docstring for the equations and references).
// Each keeps the operation order of its Python twin, so both round alike; each owns its model
// of the arm and its own state (an integral, an estimate), which advances by its rate times the
// control period after every command. The loop (closed_loop.hpp) only sees ControlLaw. A law
// is built by make_law from LawParams, whose keys must be exactly the law's: a parameter the
// Python side gained and this side does not know is refused, never ignored. Each law class
// has a static `make`, registered by the law's name (dlcc.control.laws.LAWS) in law_table().
#pragma once

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "dynamics.hpp"
#include "motor_limits.hpp"
#include "riccati.hpp"

namespace dlcc {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstRowMatrixMap = Eigen::Map<const RowMatrix>;

class ControlLaw {
 public:
  virtual ~ControlLaw() = default;
  // Command tau (N m) at reference sample `sample` from the measured q (rad), qd (rad/s);
  // then the law's state advances by one control period.
  virtual void command(Eigen::Index sample, const Vector& q, const Vector& qd, Vector& tau) = 0;
  // The law's state (empty for a law without one).
  virtual const Vector& state() const { return empty_; }

 private:
  Vector empty_;
};

// Joint references sampled on the simulation grid: (samples, dof) row-major views.
struct Reference {
  ConstRowMatrixMap q, qd, qdd;
};

// A law's parameters by name, as the Python side sent them (dlcc.simulation.kernel).
struct LawParams {
  std::string name;
  std::map<std::string, Vector> vectors;
  std::map<std::string, Matrix> matrices;
  std::map<std::string, double> scalars;
  std::map<std::string, std::shared_ptr<Dynamics>> models;  // the law's models of the arm

  // Refuse any key beyond `allowed` and require each of them.
  void expect(const std::set<std::string>& allowed) const {
    std::set<std::string> given;
    for (const auto& kv : vectors) given.insert(kv.first);
    for (const auto& kv : matrices) given.insert(kv.first);
    for (const auto& kv : scalars) given.insert(kv.first);
    for (const auto& kv : models) given.insert(kv.first);
    for (const auto& key : given)
      if (allowed.count(key) == 0)
        throw std::invalid_argument("the compiled engine's law " + name +
                                    " does not implement parameter '" + key + "'");
    for (const auto& key : allowed)
      if (given.count(key) == 0)
        throw std::invalid_argument("law " + name + ": parameter '" + key + "' missing");
  }
  const Vector& vector(const std::string& key, Eigen::Index size) const {
    const Vector& v = vectors.at(key);
    if (v.size() != size)
      throw std::invalid_argument("law " + name + ": parameter '" + key + "' needs " +
                                  std::to_string(size) + " values");
    return v;
  }
  const Matrix& matrix(const std::string& key, Eigen::Index rows, Eigen::Index cols) const {
    const Matrix& m = matrices.at(key);
    if (m.rows() != rows || m.cols() != cols)
      throw std::invalid_argument("law " + name + ": parameter '" + key + "' needs shape (" +
                                  std::to_string(rows) + ", " + std::to_string(cols) + ")");
    return m;
  }
  double scalar(const std::string& key) const { return scalars.at(key); }
};

// What make_law hands every law's factory besides its parameters.
struct LawBuild {
  const LawParams& params;
  Eigen::Index dof;
  double control_period;
  Reference reference;
  // The law's model `key`, checked to have the plant's joints.
  std::shared_ptr<Dynamics> model(const std::string& key) const {
    const std::shared_ptr<Dynamics>& m = params.models.at(key);
    if (m->dof() != dof)
      throw std::invalid_argument("law " + params.name + ": model '" + key + "' has " +
                                  std::to_string(m->dof()) + " joints, the plant " +
                                  std::to_string(dof));
    return m;
  }
  const Vector& vector(const std::string& key) const { return params.vector(key, dof); }
};

// a . b summed left to right, as dlcc.control.laws.dot.
inline double dot(const Vector& a, const Vector& b) {
  double total = a[0] * b[0];
  for (Eigen::Index j = 1; j < a.size(); ++j) total = total + a[j] * b[j];
  return total;
}

// numpy.clip(x, -1, 1), NaN-propagating.
inline double unit_clip(double x) {
  if (std::isnan(x)) return x;
  return std::min(std::max(x, -1.0), 1.0);
}

// Shared by the laws: the controller's model, its workspace and the reference.
class ModelLaw : public ControlLaw {
 protected:
  ModelLaw(std::shared_ptr<Dynamics> model, Reference reference)
      : model_(std::move(model)), reference_(reference) {}
  // Row views of the reference, no copies (the loop calls these every control sample).
  auto q_d(Eigen::Index i) const { return reference_.q.row(i).transpose(); }
  auto qd_d(Eigen::Index i) const { return reference_.qd.row(i).transpose(); }
  auto qdd_d(Eigen::Index i) const { return reference_.qdd.row(i).transpose(); }
  std::shared_ptr<Dynamics> model_;
  Reference reference_;
};

// fl: U = RNEA(q, qd, V) (+ tau_f(qd) where the model holds the friction),
// V = qdd_d - Kd (qd - qd_d) - Kp (q - q_d).
class FeedbackLinearization final : public ModelLaw {
 public:
  FeedbackLinearization(std::shared_ptr<Dynamics> model, Vector kp, Vector kd, Reference reference,
                        JointFriction friction = {})
      : ModelLaw(std::move(model), reference), kp_(std::move(kp)), kd_(std::move(kd)),
        friction_(std::move(friction)) {}
  static std::unique_ptr<ControlLaw> make(const LawBuild& b) {
    JointFriction friction;  // the model's friction, where it holds one
    if (b.params.vectors.count("friction.viscous") != 0) {
      b.params.expect({"model", "kp", "kd", "friction.viscous", "friction.coulomb",
                       "friction.speed_scale"});
      friction = {b.vector("friction.viscous"), b.vector("friction.coulomb"),
                  b.params.scalar("friction.speed_scale")};
    } else {
      b.params.expect({"model", "kp", "kd"});
    }
    return std::make_unique<FeedbackLinearization>(b.model("model"), b.vector("kp"),
                                                   b.vector("kd"), b.reference,
                                                   std::move(friction));
  }

  void command(Eigen::Index i, const Vector& q, const Vector& qd, Vector& tau) override {
    outer_ = qdd_d(i) - kd_.cwiseProduct(qd - qd_d(i)) - kp_.cwiseProduct(q - q_d(i));
    model_->inverse(q, qd, outer_, tau);
    if (friction_.active())
      for (Eigen::Index j = 0; j < tau.size(); ++j) tau[j] = tau[j] + friction_.at(j, qd[j]);
  }

 private:
  Vector kp_, kd_, outer_;
  JointFriction friction_;
};

// pd-gravity: U = G(q) - Kp (q - q_d) - Kd (qd - qd_d), torque gains.
class PdGravity final : public ModelLaw {
 public:
  PdGravity(std::shared_ptr<Dynamics> model, Vector kp, Vector kd, Reference reference)
      : ModelLaw(std::move(model), reference), kp_(std::move(kp)), kd_(std::move(kd)) {}
  static std::unique_ptr<ControlLaw> make(const LawBuild& b) {
    b.params.expect({"model", "kp", "kd"});
    return std::make_unique<PdGravity>(b.model("model"), b.vector("kp"), b.vector("kd"),
                                       b.reference);
  }

  void command(Eigen::Index i, const Vector& q, const Vector& qd, Vector& tau) override {
    model_->gravity(q, gravity_);
    tau = gravity_ - kp_.cwiseProduct(q - q_d(i)) - kd_.cwiseProduct(qd - qd_d(i));
  }

 private:
  Vector kp_, kd_, gravity_;
};

// pid-fl: V = qdd_d - Kd e' - Kp e - Ki z; z += T e except on joints whose command is beyond
// the motor bounds at the measured speed (clamping anti-windup).
class PidFeedbackLinearization final : public ModelLaw {
 public:
  PidFeedbackLinearization(std::shared_ptr<Dynamics> model, Vector kp, Vector kd, Vector ki,
                           Vector stall_torque, Vector slope, double control_period,
                           Reference reference)
      : ModelLaw(std::move(model), reference), kp_(std::move(kp)), kd_(std::move(kd)),
        ki_(std::move(ki)), stall_torque_(std::move(stall_torque)), slope_(std::move(slope)),
        period_(control_period), state_(Vector::Zero(kp_.size())), rate_(kp_.size()) {}
  static std::unique_ptr<ControlLaw> make(const LawBuild& b) {
    b.params.expect({"model", "kp", "kd", "ki", "limits.stall_torque", "limits.slope"});
    return std::make_unique<PidFeedbackLinearization>(
        b.model("model"), b.vector("kp"), b.vector("kd"), b.vector("ki"),
        b.vector("limits.stall_torque"), b.vector("limits.slope"), b.control_period,
        b.reference);
  }

  void command(Eigen::Index i, const Vector& q, const Vector& qd, Vector& tau) override {
    const Vector error = q - q_d(i);
    outer_ = qdd_d(i) - kd_.cwiseProduct(qd - qd_d(i)) - kp_.cwiseProduct(error) -
             ki_.cwiseProduct(state_);
    model_->inverse(q, qd, outer_, tau);
    for (Eigen::Index j = 0; j < tau.size(); ++j) {
      const auto [low, high] = motor_bounds(stall_torque_[j], slope_[j], qd[j]);
      rate_[j] = (tau[j] < low || tau[j] > high) ? 0.0 : error[j];
    }
    state_ = state_ + period_ * rate_;
  }
  const Vector& state() const override { return state_; }

 private:
  Vector kp_, kd_, ki_, stall_torque_, slope_;
  double period_;
  Vector state_, rate_, outer_;
};

// The reference velocity and acceleration of the sliding surface s = e' + Lambda e.
struct Surface {
  Vector qd_r, qdd_r, s;
  template <typename Row>
  void update(const Vector& lam, const Vector& q, const Vector& qd, const Row& q_d,
              const Row& qd_d, const Row& qdd_d) {
    const Vector error = q - q_d, rate_error = qd - qd_d;
    qd_r = qd_d - lam.cwiseProduct(error);
    qdd_r = qdd_d - lam.cwiseProduct(rate_error);
    s = rate_error + lam.cwiseProduct(error);
  }
};

// sliding-mode: U = M qdd_r + C qd_r + G - K sat(s / phi).
class SlidingMode final : public ModelLaw {
 public:
  SlidingMode(std::shared_ptr<Dynamics> model, Vector lam, Vector switching_gain, Vector boundary_layer,
              Reference reference)
      : ModelLaw(std::move(model), reference), lam_(std::move(lam)),
        switching_gain_(std::move(switching_gain)), boundary_layer_(std::move(boundary_layer)) {}
  static std::unique_ptr<ControlLaw> make(const LawBuild& b) {
    b.params.expect({"model", "lam", "switching_gain", "boundary_layer"});
    return std::make_unique<SlidingMode>(b.model("model"), b.vector("lam"),
                                         b.vector("switching_gain"), b.vector("boundary_layer"),
                                         b.reference);
  }

  void command(Eigen::Index i, const Vector& q, const Vector& qd, Vector& tau) override {
    surface_.update(lam_, q, qd, q_d(i), qd_d(i), qdd_d(i));
    model_->reference_torque(q, qd, surface_.qd_r, surface_.qdd_r, tau);
    for (Eigen::Index j = 0; j < tau.size(); ++j)
      tau[j] = tau[j] - switching_gain_[j] * unit_clip(surface_.s[j] / boundary_layer_[j]);
  }

 private:
  Vector lam_, switching_gain_, boundary_layer_;
  Surface surface_;
};

// adaptive: U = tau_r0 + m Y - K_D s, Y = tau_r1 - tau_r0; m += T (-gamma Y.s), m >= 0.
class AdaptiveMass final : public ModelLaw {
 public:
  AdaptiveMass(std::shared_ptr<Dynamics> model, std::shared_ptr<Dynamics> unit_model, Vector lam, Vector damping,
               double adaptation_gain, double initial_mass, double control_period,
               Reference reference)
      : ModelLaw(std::move(model), reference), unit_model_(std::move(unit_model)), lam_(std::move(lam)), damping_(std::move(damping)),
        gamma_(adaptation_gain), period_(control_period), state_(1) {
    state_[0] = initial_mass;
  }
  static std::unique_ptr<ControlLaw> make(const LawBuild& b) {
    b.params.expect({"model", "unit_model", "lam", "damping", "adaptation_gain",
                     "initial_mass_kg"});
    return std::make_unique<AdaptiveMass>(
        b.model("model"), b.model("unit_model"), b.vector("lam"), b.vector("damping"),
        b.params.scalar("adaptation_gain"), b.params.scalar("initial_mass_kg"),
        b.control_period, b.reference);
  }

  void command(Eigen::Index i, const Vector& q, const Vector& qd, Vector& tau) override {
    surface_.update(lam_, q, qd, q_d(i), qd_d(i), qdd_d(i));
    model_->reference_torque(q, qd, surface_.qd_r, surface_.qdd_r, tau_r0_);
    unit_model_->reference_torque(q, qd, surface_.qd_r, surface_.qdd_r, tau_r1_);
    regressor_ = tau_r1_ - tau_r0_;
    tau = tau_r0_ + state_[0] * regressor_ - damping_.cwiseProduct(surface_.s);
    double rate = -gamma_ * dot(regressor_, surface_.s);
    if (state_[0] <= 0.0 && rate < 0.0) rate = 0.0;
    state_[0] = std::max(state_[0] + period_ * rate, 0.0);
  }
  const Vector& state() const override { return state_; }

 private:
  std::shared_ptr<Dynamics> unit_model_;
  Vector lam_, damping_, tau_r0_, tau_r1_, regressor_;
  double gamma_, period_;
  Vector state_;
  Surface surface_;
};

// The error x = (q - q_d, qd - qd_d) and the feedforward M qdd_d + C(q, qd) qd_d + G of the
// Riccati laws (dlcc.control.laws: their error dynamics).
class RiccatiLaw : public ModelLaw {
 protected:
  RiccatiLaw(std::shared_ptr<Dynamics> model, Reference reference)
      : ModelLaw(std::move(model), reference) {}
  void error_and_feedforward(Eigen::Index i, const Vector& q, const Vector& qd) {
    const Eigen::Index n = q.size();
    qd_d_ = qd_d(i);
    qdd_d_ = qdd_d(i);
    x_.resize(2 * n);
    x_.head(n) = q - q_d(i);
    x_.tail(n) = qd - qd_d_;
    model_->reference_torque(q, qd, qd_d_, qdd_d_, feedforward_);
  }
  Vector x_, qd_d_, qdd_d_, feedforward_;
};

// lqr: U = M qdd_d + C qd_d + G - K x, K constant (computed by the Python side).
class Lqr final : public RiccatiLaw {
 public:
  Lqr(std::shared_ptr<Dynamics> model, Matrix gain, Reference reference)
      : RiccatiLaw(std::move(model), reference), gain_(std::move(gain)) {}
  static std::unique_ptr<ControlLaw> make(const LawBuild& b) {
    b.params.expect({"model", "gain"});
    return std::make_unique<Lqr>(b.model("model"), b.params.matrix("gain", b.dof, 2 * b.dof),
                                 b.reference);
  }

  void command(Eigen::Index i, const Vector& q, const Vector& qd, Vector& tau) override {
    error_and_feedforward(i, q, qd);
    tau = feedforward_ - matvec(gain_, x_);
  }

 private:
  Matrix gain_;
};

// sdre: U = M qdd_d + C qd_d + G - R^-1 B(q)^T P x, P the CARE's stabilising solution for
// A(q, qd) = [[0, I], [0, -M^-1 C]], B(q) = [[0], [M^-1]] at every control sample, by
// Newton-Kleinman from the previous sample's P and Schur form (riccati.hpp). M and C are read
// off the model's reference torque column by column (M e_j + G and C e_j + G, less G), so the
// law runs on either dynamics engine.
class Sdre final : public RiccatiLaw {
 public:
  Sdre(std::shared_ptr<Dynamics> model, Matrix state_weight, Matrix input_weight,
       Reference reference)
      : RiccatiLaw(std::move(model), reference), q_(std::move(state_weight)),
        r_(std::move(input_weight)), r_factor_(r_) {}
  static std::unique_ptr<ControlLaw> make(const LawBuild& b) {
    b.params.expect({"model", "state_weight", "input_weight"});
    return std::make_unique<Sdre>(b.model("model"),
                                  b.params.matrix("state_weight", 2 * b.dof, 2 * b.dof),
                                  b.params.matrix("input_weight", b.dof, b.dof), b.reference);
  }

  void command(Eigen::Index i, const Vector& q, const Vector& qd, Vector& tau) override {
    error_and_feedforward(i, q, qd);
    const Eigen::Index n = q.size();
    zero_.setZero(n);
    unit_.setZero(n);
    model_->gravity(q, gravity_);
    mass_.resize(n, n);
    coriolis_.resize(n, n);
    for (Eigen::Index j = 0; j < n; ++j) {
      unit_.setZero();
      unit_[j] = 1.0;
      model_->reference_torque(q, qd, zero_, unit_, column_);
      mass_.col(j) = column_ - gravity_;
      model_->reference_torque(q, qd, unit_, zero_, column_);
      coriolis_.col(j) = column_ - gravity_;
    }
    const Matrix inverse = mass_.llt().solve(Matrix::Identity(n, n));
    a_.setZero(2 * n, 2 * n);
    b_.setZero(2 * n, n);
    a_.topRightCorner(n, n).setIdentity();
    a_.bottomRightCorner(n, n).noalias() = -inverse * coriolis_;
    b_.bottomRows(n) = inverse;
    p_ = solve_riccati(a_, b_, q_, r_, p_, work_);
    tau = feedforward_ - r_factor_.solve(b_.transpose() * p_) * x_;
  }

 private:
  Matrix q_, r_;
  Eigen::LLT<Matrix> r_factor_;
  Matrix p_;  // the previous sample's solution (the warm start)
  RiccatiWorkspace work_;  // and its solver's kept Schur form (riccati.hpp)
  Vector zero_, unit_, column_, gravity_;
  Matrix mass_, coriolis_, a_, b_;
};

// Every law by name: the twins of dlcc.control.laws.LAWS.
using LawFactory = std::unique_ptr<ControlLaw> (*)(const LawBuild&);
inline const std::map<std::string, LawFactory>& law_table() {
  static const std::map<std::string, LawFactory> table = {
      {"fl", &FeedbackLinearization::make},
      {"pd-gravity", &PdGravity::make},
      {"pid-fl", &PidFeedbackLinearization::make},
      {"sliding-mode", &SlidingMode::make},
      {"adaptive", &AdaptiveMass::make},
      {"lqr", &Lqr::make},
      {"sdre", &Sdre::make},
  };
  return table;
}

// The law named by params, its parameter set checked exactly.
inline std::unique_ptr<ControlLaw> make_law(const LawParams& p, Eigen::Index dof,
                                            double control_period, Reference reference) {
  const auto found = law_table().find(p.name);
  if (found == law_table().end())
    throw std::invalid_argument("the compiled engine has no control law '" + p.name + "'");
  return found->second(LawBuild{p, dof, control_period, reference});
}

}  // namespace dlcc
