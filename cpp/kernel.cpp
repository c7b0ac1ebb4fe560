// dlcc._kernel: the compiled closed loop, bound to Python with nanobind.
//
// Models arrive as Pinocchio binary archives (Model.saveToBinary from the same Pinocchio
// build, so every double is passed exactly); arrays are C-contiguous float64. The loop runs
// with the GIL released, so several simulations proceed on threads at once.
#include <cstring>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include <boost/asio/streambuf.hpp>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <pinocchio/serialization.hpp>

#include "closed_loop.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using Array1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Array2 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using OutArray = nb::ndarray<nb::numpy, double, nb::ndim<2>>;

pinocchio::Model load_model(const std::string& archive) {
  boost::asio::streambuf buffer;
  buffer.sputn(archive.data(), static_cast<std::streamsize>(archive.size()));
  pinocchio::Model model;
  model.loadFromBinary(buffer);
  return model;
}

dlcc::Vector vector(const Array1& a, Eigen::Index size, const char* name) {
  if (static_cast<Eigen::Index>(a.shape(0)) != size)
    throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(size) +
                                " values, got " + std::to_string(a.shape(0)));
  return Eigen::Map<const dlcc::Vector>(a.data(), size);
}

dlcc::ConstRowMatrixMap matrix(const Array2& a, Eigen::Index rows, Eigen::Index cols,
                               const char* name) {
  if (static_cast<Eigen::Index>(a.shape(0)) != rows ||
      static_cast<Eigen::Index>(a.shape(1)) != cols)
    throw std::invalid_argument(std::string(name) + ": expected shape (" +
                                std::to_string(rows) + ", " + std::to_string(cols) + ")");
  return dlcc::ConstRowMatrixMap(a.data(), rows, cols);
}

// A log matrix handed to numpy without copying; its first `rows` rows are visible.
OutArray to_numpy(dlcc::RowMatrix&& m, Eigen::Index rows) {
  auto* owned = new dlcc::RowMatrix(std::move(m));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<dlcc::RowMatrix*>(p); });
  return OutArray(owned->data(), {static_cast<size_t>(rows), static_cast<size_t>(owned->cols())},
                  owner);
}

nb::dict run_feedback_linearization(
    nb::bytes plant_model, nb::bytes controller_model, size_t tool_frame, Array1 kp, Array1 kd,
    Array2 reference_q, Array2 reference_qd, Array2 reference_qdd, Array1 q0, Array1 qd0,
    double step, int64_t steps, int control_every, int delay_samples, Array1 stall_torque,
    Array1 slope, Array1 speed_limit, double encoder_resolution,
    std::optional<Array2> position_noise, std::optional<Array2> velocity_noise,
    std::optional<nb::callable> progress) {
  const std::string plant_archive(plant_model.c_str(), plant_model.size());
  const std::string controller_archive(controller_model.c_str(), controller_model.size());
  if (steps < 1 || control_every < 1 || delay_samples < 0 || !(step > 0.0))
    throw std::invalid_argument("need steps >= 1, control_every >= 1, delay_samples >= 0, "
                                "step > 0");
  dlcc::LoopLogs logs;
  {
    nb::gil_scoped_release unlocked;
    const pinocchio::Model plant = load_model(plant_archive);
    const pinocchio::Model controller = load_model(controller_archive);
    const Eigen::Index dof = plant.nv, rows = steps + 1;
    if (controller.nv != dof)
      throw std::invalid_argument("plant and controller models differ in joint count");
    if (tool_frame >= plant.frames.size())
      throw std::invalid_argument("tool frame index out of range");
    const Eigen::Index samples = steps / control_every + 1;
    dlcc::LoopSettings settings;
    settings.step = step;
    settings.steps = steps;
    settings.control_every = control_every;
    settings.delay_samples = delay_samples;
    settings.encoder_resolution = encoder_resolution;
    settings.speed_limit = vector(speed_limit, dof, "speed_limit");
    settings.tool_frame = tool_frame;
    // Every poll_every steps: take the GIL, let Python handle Ctrl-C (KeyboardInterrupt ends
    // the run) and report progress (steps done, steps in all).
    settings.poll = [&](Eigen::Index done) {
      nb::gil_scoped_acquire locked;
      if (PyErr_CheckSignals() != 0) throw nb::python_error();
      if (progress) (*progress)(static_cast<int64_t>(done), steps);
    };
    if (position_noise)
      settings.position_noise = matrix(*position_noise, samples, dof, "position_noise").data();
    if (velocity_noise)
      settings.velocity_noise = matrix(*velocity_noise, samples, dof, "velocity_noise").data();
    const dlcc::MotorLimits limits{vector(stall_torque, dof, "stall_torque"),
                                   vector(slope, dof, "slope")};
    dlcc::FeedbackLinearization law(
        controller, vector(kp, dof, "kp"), vector(kd, dof, "kd"),
        dlcc::Reference{matrix(reference_q, rows, dof, "reference_q"),
                        matrix(reference_qd, rows, dof, "reference_qd"),
                        matrix(reference_qdd, rows, dof, "reference_qdd")});
    logs = dlcc::run_fixed_step(plant, limits, law, settings, vector(q0, dof, "q0"),
                                vector(qd0, dof, "qd0"));
  }
  const Eigen::Index filled = logs.filled;
  nb::dict out;
  out["q"] = to_numpy(std::move(logs.q), filled);
  out["qd"] = to_numpy(std::move(logs.qd), filled);
  out["tau_command"] = to_numpy(std::move(logs.tau_command), filled);
  out["tau_applied"] = to_numpy(std::move(logs.tau_applied), filled);
  out["tool_position"] = to_numpy(std::move(logs.tool_position), filled);
  out["samples"] = static_cast<int64_t>(filled);
  out["diverged"] = logs.status == dlcc::Status::diverged;
  dlcc::RowMatrix last = logs.diverged_qd.transpose();
  out["diverged_qd"] = to_numpy(std::move(last), last.rows());
  return out;
}

}  // namespace

NB_MODULE(_kernel, m) {
  m.doc() = "dlcc's compiled closed loop (see dlcc.kernel for the Python face)";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  m.def("run_feedback_linearization", &run_feedback_linearization, "plant_model"_a,
        "controller_model"_a, "tool_frame"_a, "kp"_a, "kd"_a, "reference_q"_a,
        "reference_qd"_a, "reference_qdd"_a, "q0"_a, "qd0"_a, "step"_a, "steps"_a,
        "control_every"_a, "delay_samples"_a, "stall_torque"_a, "slope"_a, "speed_limit"_a,
        "encoder_resolution"_a, "position_noise"_a.none(), "velocity_noise"_a.none(),
        "progress"_a.none() = nb::none(),
        "Fixed-step closed loop under the FL law; see cpp/closed_loop.hpp.");
}
