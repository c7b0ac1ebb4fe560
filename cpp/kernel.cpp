// dlcc._kernel: the compiled closed loop, bound to Python with nanobind.
//
// Models arrive as Pinocchio binary archives (Model.saveToBinary from the same Pinocchio
// build, so every double is passed exactly); arrays are C-contiguous float64. The loop runs
// with the GIL released, so several simulations proceed on threads at once.
#include <cstring>
#include <memory>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>

#include <boost/asio/streambuf.hpp>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <pinocchio/serialization.hpp>

#include "closed_loop.hpp"
#include "metrics.hpp"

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

// The keys of the spec dict dlcc.simulation.kernel sends: exactly these, each required, so a
// field the Python side gains cannot be dropped here without an error.
const std::set<std::string> kSpecKeys = {
    "plant_model", "tool_frame", "stall_torque", "slope", "speed_limit", "reference_q",
    "reference_qd", "reference_qdd", "q0", "qd0", "step", "steps", "control_every",
    "delay_samples", "encoder_resolution", "position_noise", "velocity_noise", "law",
    "generated", "friction"};

void check_keys(const nb::dict& spec) {
  std::set<std::string> given;
  for (auto item : spec) {
    const std::string key = nb::cast<std::string>(item.first);
    if (kSpecKeys.count(key) == 0)
      throw std::invalid_argument("the compiled engine does not implement spec field '" + key +
                                  "'");
    given.insert(key);
  }
  for (const auto& key : kSpecKeys)
    if (given.count(key) == 0)
      throw std::invalid_argument("spec field '" + key + "' missing");
}

std::string bytes_of(nb::handle value) {
  const nb::bytes b = nb::cast<nb::bytes>(value);
  return std::string(b.c_str(), b.size());
}

// The law's parameters with the GIL held; models stay archives until the GIL is released.
struct LawArgs {
  dlcc::LawParams params;
  std::map<std::string, std::string> archives;
};

LawArgs law_args(const nb::dict& law) {
  LawArgs out;
  for (auto item : law) {
    const std::string key = nb::cast<std::string>(item.first);
    nb::handle value = item.second;
    if (key == "name") {
      out.params.name = nb::cast<std::string>(value);
    } else if (nb::isinstance<nb::bytes>(value)) {
      out.archives[key] = bytes_of(value);
    } else if (nb::isinstance<nb::float_>(value) || nb::isinstance<nb::int_>(value)) {
      out.params.scalars[key] = nb::cast<double>(value);
    } else if (nb::cast<nb::ndarray<const double, nb::device::cpu>>(value).ndim() == 2) {
      // a matrix, row-major
      const Array2 a = nb::cast<Array2>(value);
      out.params.matrices[key] = dlcc::ConstRowMatrixMap(a.data(), a.shape(0), a.shape(1));
    } else {
      const Array1 a = nb::cast<Array1>(value);
      out.params.vectors[key] = Eigen::Map<const dlcc::Vector>(a.data(), a.shape(0));
    }
  }
  if (out.params.name.empty()) throw std::invalid_argument("law: name missing");
  return out;
}

// "generated": None (every model on Pinocchio's library), or for each model (the plant's,
// "plant_model", and each of the law's, by its key) the path of its geometry's generated
// dynamics library (dlcc.dynamics.generated.engine_library).
std::map<std::string, std::string> generated_paths(nb::handle value,
                                                   const std::set<std::string>& models) {
  std::map<std::string, std::string> out;
  if (value.is_none()) return out;
  for (auto item : nb::cast<nb::dict>(value))
    out[nb::cast<std::string>(item.first)] = nb::cast<std::string>(item.second);
  for (const auto& kv : out)
    if (models.count(kv.first) == 0)
      throw std::invalid_argument("generated: '" + kv.first + "' is not a model of the spec");
  for (const auto& key : models)
    if (out.count(key) == 0)
      throw std::invalid_argument("generated: no library for model '" + key + "'");
  return out;
}

// A model's dynamics on the engine the spec asks for.
std::shared_ptr<dlcc::Dynamics> dynamics_of(const pinocchio::Model& model, const std::string& key,
                                            const std::map<std::string, std::string>& generated) {
  if (generated.empty()) return std::make_shared<dlcc::PinocchioDynamics>(model);
  return std::make_shared<dlcc::GeneratedDynamics>(
      dlcc::GeneratedLibrary::open(generated.at(key)), model);
}

// "friction": None (frictionless drives), or {"viscous", "coulomb": (dof,) arrays,
// "speed_scale": v_s in rad/s}, exactly those keys.
dlcc::JointFriction friction_of(nb::handle value, Eigen::Index dof) {
  dlcc::JointFriction out;
  if (value.is_none()) return out;
  const nb::dict table = nb::cast<nb::dict>(value);
  if (table.size() != 3 || !table.contains("viscous") || !table.contains("coulomb") ||
      !table.contains("speed_scale"))
    throw std::invalid_argument("friction: needs exactly viscous, coulomb and speed_scale");
  out.viscous = vector(nb::cast<Array1>(table["viscous"]), dof, "friction.viscous");
  out.coulomb = vector(nb::cast<Array1>(table["coulomb"]), dof, "friction.coulomb");
  out.speed_scale = nb::cast<double>(table["speed_scale"]);
  if (!(out.speed_scale > 0.0)) throw std::invalid_argument("friction: speed_scale must be > 0");
  return out;
}

nb::dict run(nb::dict spec, std::optional<nb::callable> progress) {
  check_keys(spec);
  const std::string plant_archive = bytes_of(spec["plant_model"]);
  LawArgs law = law_args(nb::cast<nb::dict>(spec["law"]));
  std::set<std::string> model_keys = {"plant_model"};
  for (const auto& kv : law.archives) model_keys.insert(kv.first);
  const auto generated = generated_paths(spec["generated"], model_keys);
  const auto tool_frame = nb::cast<size_t>(spec["tool_frame"]);
  const auto step = nb::cast<double>(spec["step"]);
  const auto steps = nb::cast<int64_t>(spec["steps"]);
  const auto control_every = nb::cast<int>(spec["control_every"]);
  const auto delay_samples = nb::cast<int>(spec["delay_samples"]);
  const auto encoder_resolution = nb::cast<double>(spec["encoder_resolution"]);
  const Array1 stall_torque = nb::cast<Array1>(spec["stall_torque"]);
  const Array1 slope = nb::cast<Array1>(spec["slope"]);
  const Array1 speed_limit = nb::cast<Array1>(spec["speed_limit"]);
  const Array1 q0 = nb::cast<Array1>(spec["q0"]), qd0 = nb::cast<Array1>(spec["qd0"]);
  const dlcc::JointFriction friction = friction_of(spec["friction"], q0.shape(0));
  const Array2 reference_q = nb::cast<Array2>(spec["reference_q"]);
  const Array2 reference_qd = nb::cast<Array2>(spec["reference_qd"]);
  const Array2 reference_qdd = nb::cast<Array2>(spec["reference_qdd"]);
  std::optional<Array2> position_noise, velocity_noise;
  if (!spec["position_noise"].is_none())
    position_noise = nb::cast<Array2>(spec["position_noise"]);
  if (!spec["velocity_noise"].is_none())
    velocity_noise = nb::cast<Array2>(spec["velocity_noise"]);
  if (steps < 1 || control_every < 1 || delay_samples < 0 || !(step > 0.0))
    throw std::invalid_argument("need steps >= 1, control_every >= 1, delay_samples >= 0, "
                                "step > 0");
  dlcc::LoopLogs logs;
  {
    nb::gil_scoped_release unlocked;
    const pinocchio::Model plant = load_model(plant_archive);
    for (const auto& kv : law.archives)
      law.params.models[kv.first] = dynamics_of(load_model(kv.second), kv.first, generated);
    const auto plant_dynamics = dynamics_of(plant, "plant_model", generated);
    const Eigen::Index dof = plant.nv, rows = steps + 1;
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
    const dlcc::Reference reference{matrix(reference_q, rows, dof, "reference_q"),
                                    matrix(reference_qd, rows, dof, "reference_qd"),
                                    matrix(reference_qdd, rows, dof, "reference_qdd")};
    // The control period as the Python twin computes it: control_every * step.
    auto controller = dlcc::make_law(law.params, dof, control_every * step, reference);
    if (friction.active() && friction.viscous.size() != dof)
      throw std::invalid_argument("friction: expected one value per joint");
    logs = dlcc::run_fixed_step(*plant_dynamics, limits, friction, *controller, settings,
                                vector(q0, dof, "q0"), vector(qd0, dof, "qd0"));
  }
  const Eigen::Index filled = logs.filled;
  nb::dict out;
  out["q"] = to_numpy(std::move(logs.q), filled);
  out["qd"] = to_numpy(std::move(logs.qd), filled);
  out["tau_command"] = to_numpy(std::move(logs.tau_command), filled);
  out["tau_applied"] = to_numpy(std::move(logs.tau_applied), filled);
  out["tool_position"] = to_numpy(std::move(logs.tool_position), filled);
  out["law_state"] = to_numpy(std::move(logs.law_state), filled);
  out["samples"] = static_cast<int64_t>(filled);
  out["diverged"] = logs.status == dlcc::Status::diverged;
  dlcc::RowMatrix last = logs.diverged_qd.transpose();
  out["diverged_qd"] = to_numpy(std::move(last), last.rows());
  return out;
}

// The stabilising solution P of A^T P + P A - P B R^-1 B^T P + Q = 0 by the SDRE law's solver
// (riccati.hpp), from a warm start P0 (or cold where P0 has no entries): for tests.
OutArray riccati(const Array2& a, const Array2& b, const Array2& q, const Array2& r,
                 const Array2& warm) {
  const auto n = static_cast<Eigen::Index>(a.shape(0)), m = static_cast<Eigen::Index>(b.shape(1));
  dlcc::Matrix start;
  if (warm.size() != 0) start = matrix(warm, n, n, "warm");
  dlcc::Matrix p = dlcc::solve_riccati(matrix(a, n, n, "a"), matrix(b, n, m, "b"),
                                       matrix(q, n, n, "q"), matrix(r, m, m, "r"), start);
  dlcc::RowMatrix out = p;
  return to_numpy(std::move(out), n);
}


// A (rows, cols) array's data, or invalid_argument naming it.
const double* shaped(const Array2& a, size_t rows, size_t cols, const char* name) {
  if (a.shape(0) != rows || a.shape(1) != cols)
    throw std::invalid_argument(std::string(name) + ": expected shape (" + std::to_string(rows) +
                                ", " + std::to_string(cols) + "), got (" +
                                std::to_string(a.shape(0)) + ", " + std::to_string(a.shape(1)) +
                                ")");
  return a.data();
}

const double* sized(const Array1& a, size_t size, const char* name) {
  if (a.shape(0) != size)
    throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(size) +
                                " values, got " + std::to_string(a.shape(0)));
  return a.data();
}

nb::list float_list(const std::vector<double>& values) {
  nb::list out;
  for (double value : values) out.append(nb::float_(value));
  return out;
}

// The fields of dlcc.simulation.metrics.Metrics (by name, with their Python types) of one run
// (cpp/metrics.hpp; compute_metrics is its Python twin).
nb::dict metrics(const Array1& t, const Array2& q, const Array2& q_d, const Array2& qd,
                 const Array2& tau_command, const Array2& tool, const Array2& tool_desired,
                 const Array1& stall_torque, const Array1& slope,
                 std::optional<Array1> q_min, std::optional<Array1> q_max) {
  const size_t n = t.shape(0), dof = q.shape(1);
  dlcc::RunArrays run;
  run.samples = static_cast<std::ptrdiff_t>(n);
  run.dof = static_cast<std::ptrdiff_t>(dof);
  run.t = t.data();
  run.q = shaped(q, n, dof, "q");
  run.q_desired = shaped(q_d, n, dof, "q_d");
  run.qd = shaped(qd, n, dof, "qd");
  run.tau_command = shaped(tau_command, n, dof, "tau_command");
  run.tool = shaped(tool, n, 3, "tool");
  run.tool_desired = shaped(tool_desired, n, 3, "tool_desired");
  run.stall_torque = sized(stall_torque, dof, "stall_torque");
  run.slope = sized(slope, dof, "slope");
  if (q_min.has_value() != q_max.has_value())
    throw std::invalid_argument("q_min and q_max: give both or neither");
  if (q_min) {
    run.q_min = sized(*q_min, dof, "q_min");
    run.q_max = sized(*q_max, dof, "q_max");
  }
  dlcc::RunMetrics m;
  {
    nb::gil_scoped_release unlocked;
    m = dlcc::measure_run(run);
  }
  nb::dict out;
  out["max_error_m"] = m.max_error;
  out["max_error_time_s"] = m.max_error_time;
  out["final_error_m"] = m.final_error;
  out["rms_error_m"] = m.rms_error;
  out["max_joint_error_rad"] = float_list(m.max_joint_error);
  out["final_joint_error_rad"] = float_list(m.final_joint_error);
  const auto& use = m.torque_use;
  out["max_torque_ratio"] = use.per_joint[static_cast<size_t>(use.joint)];
  out["max_torque_ratio_per_joint"] = float_list(use.per_joint);
  out["max_torque_ratio_joint"] = static_cast<int64_t>(use.joint + 1);
  out["max_torque_ratio_time_s"] = t.data()[use.sample];
  nb::list saturated_joints;
  for (size_t j = 0; j < dof; ++j)
    if (m.beyond_joints[j]) saturated_joints.append(nb::int_(static_cast<int64_t>(j + 1)));
  out["saturated"] = nb::len(saturated_joints) > 0;
  out["saturated_time_s"] = static_cast<double>(m.beyond_samples) * m.dt;
  out["saturated_joints"] = saturated_joints;
  out["max_command_step_nm"] = float_list(m.max_command_step);
  out["position_limit_excess_rad"] = nb::none();
  out["position_limit_joint"] = nb::none();
  out["position_limit_time_s"] = nb::none();
  if (m.position_checked) {
    const auto& excess = m.position_excess;
    out["position_limit_excess_rad"] = float_list(excess.per_joint);
    if (excess.per_joint[static_cast<size_t>(excess.joint)] > 0.0) {  // beyond a limit
      out["position_limit_joint"] = static_cast<int64_t>(excess.joint + 1);
      out["position_limit_time_s"] = t.data()[excess.sample];
    }
  }
  return out;
}

}  // namespace

NB_MODULE(_kernel, m) {
  m.doc() = "dlcc's compiled closed loop (see dlcc.kernel for the Python face)";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  // dlcc's version this module was built as (pyproject.toml's, through scikit-build-core;
  // empty where the build did not give it)
  m.attr("DLCC_VERSION") = DLCC_VERSION;
  m.def("run", &run, "spec"_a, "progress"_a.none() = nb::none(),
        "Fixed-step closed loop of a resolved spec (a dict from dlcc.simulation.kernel); see "
        "cpp/closed_loop.hpp.");
  m.def("riccati", &riccati, "a"_a, "b"_a, "q"_a, "r"_a, "warm"_a,
        "The SDRE law's CARE solver (cpp/riccati.hpp): P with A^T P + P A - P B R^-1 B^T P + Q "
        "= 0, Newton-Kleinman from `warm` (a (0, 0) array: from the sign function).");
  m.def("metrics", &metrics, "t"_a, "q"_a, "q_d"_a, "qd"_a, "tau_command"_a, "tool"_a,
        "tool_desired"_a, "stall_torque"_a, "slope"_a, "q_min"_a.none() = nb::none(),
        "q_max"_a.none() = nb::none(),
        "The measures of one run as dlcc.simulation.metrics.Metrics' fields (cpp/metrics.hpp): "
        "compute_metrics compiled, bit for bit.");
}
