// dlcc._symbolic: a robot's inverse and forward dynamics as CasADi functions, with the payload
// as a symbolic input, from Pinocchio's own RNEA and ABA templates instantiated on casadi::SX.
//
// The pin wheel has no pinocchio.casadi module, but every Pinocchio algorithm is a template on
// the scalar type: the arm's Pinocchio model is rebuilt here as a ModelTpl<casadi::SX> (same
// joints in the same order, every placement, inertia, armature and gravity double exact), a
// symbolic payload is added to the body of the joint that carries the tool frame, and rnea and
// aba run on SX symbols. The expression graphs become casadi::Functions, returned serialized
// (Function::serialize), so Python's casadi.Function.deserialize gives them back.
//
// The model arrives as arrays read from the Python pin.Model (dlcc.dynamics.symbolic), not as
// a Pinocchio binary archive: deserializing one instantiates Boost.Serialization for all 25 of
// Pinocchio's joint types, which would double this module's compile time.
//
// The payload parameters p (10) are those of Pinocchio's Inertia(mass, com, inertia)
// constructor, in the tool frame:
//   p = (m, cx, cy, cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)
// m the mass (kg), c the centre of mass in the tool frame (m), I the rotational inertia about
// the centre of mass in tool-frame axes (kg m^2), its six entries in Pinocchio's Symmetric3
// order (the lower triangle row by row, as in Inertia::toDynamicParameters). The payload is
// moved into the joint frame by the tool frame's placement and added to the joint's body with
// Pinocchio's own Inertia::operator+=: the operations, in the same order, by which dlcc builds
// a model with a payload (Model::appendBodyToJoint), so p = 0 is the bare arm with no division
// by the payload mass.
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

// Pinocchio asks boost::get for a mimic joint on every model; the symbolic models below have no
// mimic type in their joint variant, where the relaxed get answers "not a mimic joint".
#define BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT
// Pinocchio's CasADi support must come before any other Pinocchio header.
#include <pinocchio/autodiff/casadi.hpp>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

namespace nb = nanobind;
using namespace nb::literals;

namespace dlcc {

// The joints of the symbolic model: dlcc's arms have 1-dof revolute and prismatic joints only
// (the TOML robots RZ, URDF ones any of these). Pinocchio's default collection has 25 joint
// types, composite and mimic among them; instantiating RNEA and ABA on casadi::SX for all of
// them takes minutes and gigabytes to compile, for these eight a fraction.
template<typename _Scalar, int _Options>
struct SymbolicJointCollectionTpl {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;

  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pinocchio::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pinocchio::JointModelPrismaticUnalignedTpl<Scalar, Options>
    JointModelPrismaticUnaligned;
  typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned,
                         JointModelPX, JointModelPY, JointModelPZ, JointModelPrismaticUnaligned>
    JointModelVariant;

  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pinocchio::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pinocchio::JointDataPrismaticUnalignedTpl<Scalar, Options>
    JointDataPrismaticUnaligned;
  typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned,
                         JointDataPX, JointDataPY, JointDataPZ, JointDataPrismaticUnaligned>
    JointDataVariant;
};

}  // namespace dlcc

namespace {

using SX = casadi::SX;
using ModelSX = pinocchio::ModelTpl<SX, 0, dlcc::SymbolicJointCollectionTpl>;
using DataSX = pinocchio::DataTpl<SX, 0, dlcc::SymbolicJointCollectionTpl>;
using JointSX = pinocchio::JointModelTpl<SX, 0, dlcc::SymbolicJointCollectionTpl>;
using VectorSX = Eigen::Matrix<SX, Eigen::Dynamic, 1>;
using Array1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Array2 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

constexpr int kPayloadParameters = 10;
constexpr int kPlacement = 12;  // rotation (row-major 3 x 3), then translation
constexpr int kInertia = 10;    // mass, centre of mass (3), inertia about it (Symmetric3 order)

// The model, as plain numbers (checked shapes), copied out of the arrays.
struct ModelNumbers {
  std::vector<std::string> kinds;  // Pinocchio's shortname without "JointModel": RZ, PX, ...
  std::vector<int64_t> parents;
  std::vector<double> axes, placements, inertias, armature, gravity, tool_placement;
  int64_t payload_joint = 0;
  double tidy_threshold = 0.0;
};

std::vector<double> copied(const double* data, size_t size) {
  return std::vector<double>(data, data + size);
}

void check_shape(size_t rows, size_t cols, size_t want_rows, size_t want_cols, const char* name) {
  if (rows != want_rows || cols != want_cols)
    throw std::invalid_argument(std::string(name) + ": expected shape (" +
                                std::to_string(want_rows) + ", " + std::to_string(want_cols) +
                                "), got (" + std::to_string(rows) + ", " +
                                std::to_string(cols) + ")");
}

// Zero the entries below `threshold` in magnitude (round-off such as cos(pi/2) = 6e-17 from a
// DH alpha of 90 degrees), so the symbolic graph drops the products with them.
void tidy(std::vector<double>& values, double threshold) {
  if (!(threshold > 0.0)) return;
  for (double& value : values)
    if (std::abs(value) < threshold) value = 0.0;
}

pinocchio::SE3Tpl<SX> placement(const double* numbers) {
  Eigen::Matrix3d rotation;
  rotation << numbers[0], numbers[1], numbers[2], numbers[3], numbers[4], numbers[5], numbers[6],
    numbers[7], numbers[8];
  const Eigen::Vector3d translation(numbers[9], numbers[10], numbers[11]);
  return pinocchio::SE3(rotation, translation).cast<SX>();
}

pinocchio::InertiaTpl<SX> inertia(const double* numbers) {
  const pinocchio::Symmetric3::Vector6 entries = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(
    numbers + 4);
  return pinocchio::Inertia(numbers[0], Eigen::Vector3d(numbers[1], numbers[2], numbers[3]),
                            pinocchio::Symmetric3(entries))
    .cast<SX>();
}

JointSX joint(const std::string& kind, const double* axis) {
  const Eigen::Vector3d direction(axis[0], axis[1], axis[2]);
  if (kind == "RX") return JointSX(pinocchio::JointModelRevoluteTpl<SX, 0, 0>());
  if (kind == "RY") return JointSX(pinocchio::JointModelRevoluteTpl<SX, 0, 1>());
  if (kind == "RZ") return JointSX(pinocchio::JointModelRevoluteTpl<SX, 0, 2>());
  if (kind == "PX") return JointSX(pinocchio::JointModelPrismaticTpl<SX, 0, 0>());
  if (kind == "PY") return JointSX(pinocchio::JointModelPrismaticTpl<SX, 0, 1>());
  if (kind == "PZ") return JointSX(pinocchio::JointModelPrismaticTpl<SX, 0, 2>());
  if (kind == "RevoluteUnaligned")
    return JointSX(pinocchio::JointModelRevoluteUnaligned(direction).cast<SX>());
  if (kind == "PrismaticUnaligned")
    return JointSX(pinocchio::JointModelPrismaticUnaligned(direction).cast<SX>());
  throw std::invalid_argument("joint type JointModel" + kind + " is not supported by the "
                              "symbolic dynamics (1-dof revolute and prismatic joints only)");
}

// The arm on casadi::SX with the symbolic payload p added to the payload joint's body.
// The joints of the model, in order, each in its parent at its placement (tidied first);
// returns their ids.
std::vector<pinocchio::JointIndex> add_joints(ModelSX& model, ModelNumbers& numbers) {
  tidy(numbers.placements, numbers.tidy_threshold);
  std::vector<pinocchio::JointIndex> ids;
  for (size_t i = 0; i < numbers.kinds.size(); ++i) {
    const int64_t parent = numbers.parents[i];
    if (parent < 0 || parent > static_cast<int64_t>(i))
      throw std::invalid_argument("joint " + std::to_string(i + 1) + ": parent " +
                                  std::to_string(parent) + " is not an earlier joint");
    ids.push_back(model.addJoint(static_cast<pinocchio::JointIndex>(parent),
                                 joint(numbers.kinds[i], &numbers.axes[3 * i]),
                                 placement(&numbers.placements[kPlacement * i]),
                                 "joint" + std::to_string(i + 1)));
  }
  return ids;
}

ModelSX symbolic_model(ModelNumbers& numbers, const SX& p) {
  tidy(numbers.tool_placement, numbers.tidy_threshold);
  ModelSX model;
  const auto ids = add_joints(model, numbers);
  const size_t joints = ids.size();
  for (size_t i = 0; i < joints; ++i)
    model.inertias[ids[i]] = inertia(&numbers.inertias[kInertia * i]);
  if (static_cast<size_t>(model.nv) != numbers.armature.size())
    throw std::invalid_argument("armature: expected " + std::to_string(model.nv) + " values");
  model.armature = Eigen::Map<const Eigen::VectorXd>(numbers.armature.data(), model.nv)
                     .cast<SX>();
  model.gravity = pinocchio::Motion(Eigen::Map<const pinocchio::Motion::Vector6>(
                                      numbers.gravity.data()))
                    .cast<SX>();
  if (numbers.payload_joint < 1 || numbers.payload_joint > static_cast<int64_t>(joints))
    throw std::invalid_argument("payload joint " + std::to_string(numbers.payload_joint) +
                                " is not a joint of the model (1.." + std::to_string(joints) +
                                ")");

  const VectorSX pe = [&p] {
    VectorSX out(kPayloadParameters);
    for (int i = 0; i < kPayloadParameters; ++i) out[i] = p(i);
    return out;
  }();
  const pinocchio::InertiaTpl<SX> payload(
    pe[0], pe.segment<3>(1), pinocchio::Symmetric3Tpl<SX>(pe.segment<6>(4)));
  model.inertias[static_cast<size_t>(numbers.payload_joint)] +=
    payload.se3Action(placement(numbers.tool_placement.data()));
  return model;
}

VectorSX entries(const SX& column) {
  VectorSX out(column.size1());
  for (casadi_int i = 0; i < column.size1(); ++i) out[i] = column(i);
  return out;
}

SX column(const VectorSX& vector) {
  SX out = SX::zeros(vector.size(), 1);
  for (Eigen::Index i = 0; i < vector.size(); ++i) out(i) = vector[i];
  return out;
}

struct Serialized {
  std::string rnea, aba;
  long nq = 0, nv = 0;
};

Serialized build(ModelNumbers& numbers) {
  const SX p = SX::sym("p", kPayloadParameters);
  const ModelSX model = symbolic_model(numbers, p);
  DataSX data(model);
  const SX q = SX::sym("q", model.nq), v = SX::sym("v", model.nv);
  const SX a = SX::sym("a", model.nv), tau = SX::sym("tau", model.nv);
  const VectorSX qe = entries(q), ve = entries(v), ae = entries(a), taue = entries(tau);

  pinocchio::rnea(model, data, qe, ve, ae);
  const casadi::Function rnea("rnea", {q, v, a, p}, {column(data.tau)}, {"q", "v", "a", "p"},
                              {"tau"});
  pinocchio::aba(model, data, qe, ve, taue, pinocchio::Convention::LOCAL);
  const casadi::Function aba("aba", {q, v, tau, p}, {column(data.ddq)},
                             {"q", "v", "tau", "p"}, {"a"});
  return {rnea.serialize(), aba.serialize(), static_cast<long>(model.nq),
          static_cast<long>(model.nv)};
}

// The arm with every body's inertia and the armature symbolic: theta = (for each joint i the
// body's mass, centre of mass (3) and inertia about it (Symmetric3 order, 6), all in joint i's
// frame, as Pinocchio stores model.inertias[i]; then the armature, nv). Only the geometry
// (joints, placements, gravity) is fixed, so one build serves every payload and every mass,
// centre of mass, inertia and rotor inertia of the same arm.
ModelSX parametric_model(ModelNumbers& numbers, const SX& theta) {
  ModelSX model;
  const auto ids = add_joints(model, numbers);
  const size_t joints = ids.size();
  for (size_t i = 0; i < joints; ++i) {
    VectorSX body(kInertia);
    for (int k = 0; k < kInertia; ++k) body[k] = theta(kInertia * static_cast<casadi_int>(i) + k);
    model.inertias[ids[i]] = pinocchio::InertiaTpl<SX>(
      body[0], body.segment<3>(1), pinocchio::Symmetric3Tpl<SX>(body.segment<6>(4)));
  }
  model.armature = VectorSX(model.nv);
  for (Eigen::Index j = 0; j < model.nv; ++j)
    model.armature[j] = theta(kInertia * static_cast<casadi_int>(joints) + j);
  model.gravity = pinocchio::Motion(Eigen::Map<const pinocchio::Motion::Vector6>(
                                      numbers.gravity.data()))
                    .cast<SX>();
  return model;
}

// matrix * vector column by column, left to right (the order of dlcc.control.laws.matvec).
VectorSX matvec(const Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic>& matrix,
                const VectorSX& vector) {
  VectorSX out = matrix.col(0) * vector[0];
  for (Eigen::Index j = 1; j < vector.size(); ++j) out = out + matrix.col(j) * vector[j];
  return out;
}

struct SerializedParametric {
  std::string rnea, aba, gravity, reference_torque, tool_position;
  long nq = 0, nv = 0, parameters = 0;
};

// rnea(q, v, a, theta), aba(q, v, tau, theta), gravity(q, theta),
// reference_torque(q, v, v_r, a_r, theta) = M(q) a_r + C(q, v) v_r + G(q), C Pinocchio's
// Coriolis matrix, and tool_position(q), the tool frame's origin in the world (m): what the
// compiled loop's plant and control laws evaluate.
SerializedParametric build_parametric(ModelNumbers& numbers) {
  const casadi_int count = kInertia * static_cast<casadi_int>(numbers.kinds.size()) +
                           static_cast<casadi_int>(numbers.armature.size());
  const SX theta = SX::sym("theta", count);
  const ModelSX model = parametric_model(numbers, theta);
  if (kInertia * static_cast<casadi_int>(numbers.kinds.size()) + model.nv != count)
    throw std::invalid_argument("armature: expected " + std::to_string(model.nv) + " values");
  DataSX data(model);
  const SX q = SX::sym("q", model.nq), v = SX::sym("v", model.nv);
  const SX a = SX::sym("a", model.nv), tau = SX::sym("tau", model.nv);
  const SX v_r = SX::sym("v_r", model.nv), a_r = SX::sym("a_r", model.nv);
  const VectorSX qe = entries(q), ve = entries(v), ae = entries(a), taue = entries(tau);

  pinocchio::rnea(model, data, qe, ve, ae);
  const casadi::Function rnea("rnea", {q, v, a, theta}, {column(data.tau)},
                              {"q", "v", "a", "theta"}, {"tau"});
  pinocchio::aba(model, data, qe, ve, taue, pinocchio::Convention::LOCAL);
  const casadi::Function aba("aba", {q, v, tau, theta}, {column(data.ddq)},
                             {"q", "v", "tau", "theta"}, {"a"});
  const VectorSX g = pinocchio::computeGeneralizedGravity(model, data, qe);
  const casadi::Function gravity("gravity", {q, theta}, {column(g)}, {"q", "theta"}, {"g"});
  pinocchio::crba(model, data, qe, pinocchio::Convention::LOCAL);
  data.M.triangularView<Eigen::StrictlyLower>() =
    data.M.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic> mass = data.M;
  const Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic> coriolis =
    pinocchio::computeCoriolisMatrix(model, data, qe, ve);
  const VectorSX reference = matvec(mass, entries(a_r)) + matvec(coriolis, entries(v_r)) + g;
  const casadi::Function reference_torque(
    "reference_torque", {q, v, v_r, a_r, theta}, {column(reference)},
    {"q", "v", "v_r", "a_r", "theta"}, {"tau"});

  if (numbers.payload_joint < 1 || numbers.payload_joint > model.njoints - 1)
    throw std::invalid_argument("tool joint " + std::to_string(numbers.payload_joint) +
                                " is not a joint of the model");
  tidy(numbers.tool_placement, numbers.tidy_threshold);
  ModelSX with_tool = model;
  const auto tool = with_tool.addFrame(pinocchio::FrameTpl<SX>(
    "tool", static_cast<pinocchio::JointIndex>(numbers.payload_joint), 0,
    placement(numbers.tool_placement.data()), pinocchio::OP_FRAME));
  DataSX tool_data(with_tool);
  pinocchio::forwardKinematics(with_tool, tool_data, qe);
  const VectorSX origin = pinocchio::updateFramePlacement(with_tool, tool_data, tool).translation();
  const casadi::Function tool_position("tool_position", {q}, {column(origin)}, {"q"},
                                       {"position"});
  return {rnea.serialize(), aba.serialize(), gravity.serialize(), reference_torque.serialize(),
          tool_position.serialize(), static_cast<long>(model.nq), static_cast<long>(model.nv),
          static_cast<long>(count)};
}

nb::dict parametric_dynamics(std::vector<std::string> kinds, std::vector<int64_t> parents,
                             Array2 axes, Array2 placements, int64_t armature_size,
                             Array1 gravity, int64_t tool_joint, Array1 tool_placement,
                             double tidy_threshold) {
  const size_t joints = kinds.size();
  if (parents.size() != joints)
    throw std::invalid_argument("parents: expected " + std::to_string(joints) + " values");
  check_shape(axes.shape(0), axes.shape(1), joints, 3, "axes");
  check_shape(placements.shape(0), placements.shape(1), joints, kPlacement, "placements");
  check_shape(gravity.shape(0), 1, 6, 1, "gravity");
  check_shape(tool_placement.shape(0), 1, kPlacement, 1, "tool_placement");
  if (armature_size < 0) throw std::invalid_argument("armature_size must be >= 0");
  ModelNumbers numbers;
  numbers.kinds = std::move(kinds);
  numbers.parents = std::move(parents);
  numbers.axes = copied(axes.data(), axes.size());
  numbers.placements = copied(placements.data(), placements.size());
  numbers.armature.assign(static_cast<size_t>(armature_size), 0.0);
  numbers.gravity = copied(gravity.data(), gravity.size());
  numbers.payload_joint = tool_joint;
  numbers.tool_placement = copied(tool_placement.data(), tool_placement.size());
  numbers.tidy_threshold = tidy_threshold;
  SerializedParametric built;
  {
    nb::gil_scoped_release unlocked;
    built = build_parametric(numbers);
  }
  nb::dict out;
  out["rnea"] = built.rnea;
  out["aba"] = built.aba;
  out["gravity"] = built.gravity;
  out["reference_torque"] = built.reference_torque;
  out["tool_position"] = built.tool_position;
  out["nq"] = built.nq;
  out["nv"] = built.nv;
  out["parameters"] = built.parameters;
  return out;
}

nb::dict symbolic_dynamics(std::vector<std::string> kinds, std::vector<int64_t> parents,
                           Array2 axes, Array2 placements, Array2 inertias, Array1 armature,
                           Array1 gravity, int64_t payload_joint, Array1 tool_placement,
                           double tidy_threshold) {
  const size_t joints = kinds.size();
  if (parents.size() != joints)
    throw std::invalid_argument("parents: expected " + std::to_string(joints) + " values");
  check_shape(axes.shape(0), axes.shape(1), joints, 3, "axes");
  check_shape(placements.shape(0), placements.shape(1), joints, kPlacement, "placements");
  check_shape(inertias.shape(0), inertias.shape(1), joints, kInertia, "inertias");
  check_shape(gravity.shape(0), 1, 6, 1, "gravity");
  check_shape(tool_placement.shape(0), 1, kPlacement, 1, "tool_placement");
  ModelNumbers numbers{std::move(kinds),
                       std::move(parents),
                       copied(axes.data(), axes.size()),
                       copied(placements.data(), placements.size()),
                       copied(inertias.data(), inertias.size()),
                       copied(armature.data(), armature.size()),
                       copied(gravity.data(), gravity.size()),
                       copied(tool_placement.data(), tool_placement.size()),
                       payload_joint,
                       tidy_threshold};
  Serialized built;
  {
    nb::gil_scoped_release unlocked;
    built = build(numbers);
  }
  nb::dict out;
  out["rnea"] = built.rnea;
  out["aba"] = built.aba;
  out["nq"] = built.nq;
  out["nv"] = built.nv;
  return out;
}

}  // namespace

NB_MODULE(_symbolic, m) {
  m.doc() = "An arm's RNEA and ABA as serialized CasADi functions, the payload an input";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  m.attr("CASADI_VERSION") = casadi::CasadiMeta::version();
  m.attr("PAYLOAD_PARAMETERS") = kPayloadParameters;
  m.def("symbolic_dynamics", &symbolic_dynamics, "kinds"_a, "parents"_a, "axes"_a,
        "placements"_a, "inertias"_a, "armature"_a, "gravity"_a, "payload_joint"_a,
        "tool_placement"_a, "tidy_threshold"_a = 0.0,
        "rnea(q, v, a, p) -> tau and aba(q, v, tau, p) -> a, serialized, of the arm given by "
        "its joints (kinds, parents, axes, placements in their parents: rotation row-major "
        "then translation; body inertias: mass, com, inertia about the com in Symmetric3 "
        "order), armature, gravity (linear, angular), with a payload p = (m, c, I about c: "
        "xx, xy, yy, xz, yz, zz) at tool_placement in payload_joint's frame; "
        "tidy_threshold > 0 zeroes placement entries smaller in magnitude first");
  m.def("parametric_dynamics", &parametric_dynamics, "kinds"_a, "parents"_a, "axes"_a,
        "placements"_a, "armature_size"_a, "gravity"_a, "tool_joint"_a, "tool_placement"_a,
        "tidy_threshold"_a = 0.0,
        "rnea(q, v, a, theta), aba(q, v, tau, theta), gravity(q, theta), "
        "reference_torque(q, v, v_r, a_r, theta) and tool_position(q) (the origin of the "
        "frame at tool_placement in tool_joint), serialized, of the arm's geometry with the "
        "inertial parameters theta symbolic: per joint the body's mass, com and inertia about "
        "the com (Symmetric3 order) in the joint frame, then the armature");
}
