// Control laws of the compiled closed loop: the command (N m) from the measured state.
//
// The loop (closed_loop.hpp) only sees the ControlLaw interface, so further laws (PD with
// gravity compensation, PID, sliding mode) are added here beside the FL law without touching it.
#pragma once

#include <Eigen/Core>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

namespace dlcc {

using Vector = Eigen::VectorXd;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstRowMatrixMap = Eigen::Map<const RowMatrix>;

class ControlLaw {
 public:
  virtual ~ControlLaw() = default;
  // Command tau (N m) at reference sample `sample` from the measured q (rad), qd (rad/s).
  virtual void command(Eigen::Index sample, const Vector& q, const Vector& qd, Vector& tau) = 0;
};

// Joint references sampled on the simulation grid: (samples, dof) row-major views.
struct Reference {
  ConstRowMatrixMap q, qd, qdd;
};

// Input-output feedback linearization, the paper's Eqs. 16 and 19, with the controller's model:
//   U = RNEA(q, qd, V),  V = qdd_d - Kd (qd - qd_d) - Kp (q - q_d).
// The expressions keep the operation order of dlcc.controller (the Python twin) so that both
// round alike.
class FeedbackLinearization final : public ControlLaw {
 public:
  FeedbackLinearization(const pinocchio::Model& model, Vector kp, Vector kd, Reference reference)
      : model_(model), data_(model), kp_(std::move(kp)), kd_(std::move(kd)),
        reference_(reference), outer_(model.nv) {}

  void command(Eigen::Index sample, const Vector& q, const Vector& qd, Vector& tau) override {
    const auto q_d = reference_.q.row(sample).transpose();
    const auto qd_d = reference_.qd.row(sample).transpose();
    const auto qdd_d = reference_.qdd.row(sample).transpose();
    outer_ = qdd_d - kd_.cwiseProduct(qd - qd_d) - kp_.cwiseProduct(q - q_d);
    using ConstRef = Eigen::Ref<const Vector>;  // the signature Pinocchio's library instantiates
    tau = pinocchio::rnea(model_, data_, ConstRef(q), ConstRef(qd), ConstRef(outer_));
  }

 private:
  const pinocchio::Model& model_;
  pinocchio::Data data_;
  Vector kp_, kd_;
  Reference reference_;
  Vector outer_;
};

}  // namespace dlcc
