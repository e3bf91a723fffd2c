#include "magloc/calib/coil_identification.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "magloc/core/coil_model_error.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/core/validate.h"

namespace magloc::calib {

namespace {

constexpr double kMmToM = 1e-3;
constexpr double kMradToRad = 1e-3;

/// The coil of `nominal` moved by parameters p = (g, dc [mm], t [mrad]).
CoilSpec Apply(const CoilSpec& nominal, const double* p) {
  CoilSpec c = nominal;
  c.gain = p[0];
  c.centre_m = nominal.centre_m + kMmToM * Eigen::Vector3d(p[1], p[2], p[3]);
  c.axis = TiltAxis(nominal.axis, kMradToRad * p[4], kMradToRad * p[5]);
  return c;
}

/// Field per ampere (T/A, board frame) of `coil` at `at_m`, from the per-ampere model.
Eigen::Vector3d CoilField(const physics::CoilFieldModel& model, const CoilSpec& coil,
                          const Eigen::Vector3d& at_m) {
  const Eigen::Vector3d d = at_m - coil.centre_m;
  const double z = d.dot(coil.axis);
  const Eigen::Vector3d radial = d - z * coil.axis;
  const double r = radial.norm();
  const physics::FieldRZ f = model.FieldPerAmp(r, z);
  Eigen::Vector3d b = f.b_z * coil.axis;
  if (r > 1e-12) b += f.b_r * radial / r;
  return coil.gain * b;
}

/// Residuals (G_emp(k) - G_model(k; p)) / sigma over the used axes of one coil.
struct CoilResidual {
  const physics::CoilFieldModel* model;
  const Rig* rig;
  CoilSpec nominal;
  std::vector<int> axes;       // sensor-major axis indices used
  std::vector<double> target;  // empirical gains (T/A)
  double sigma;
  bool fit_tilt;

  bool operator()(double const* const* params, double* residuals) const {
    double p[6];
    for (int k = 0; k < 6; ++k) p[k] = params[0][k];
    if (!fit_tilt) p[4] = p[5] = 0.0;
    const CoilSpec c = Apply(nominal, p);
    int last_sensor = -1;
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const int s = axes[j] / 3, a = axes[j] % 3;
      const SensorSite& site = rig->sensors[static_cast<std::size_t>(s)];
      if (s != last_sensor) {
        b = site.axes * CoilField(*model, c, site.position_m);
        last_sensor = s;
      }
      residuals[j] = (target[j] - b(a)) / sigma;
    }
    return true;
  }
};

double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace

std::vector<CoilSpec> CoilIdentification::Specs() const {
  std::vector<CoilSpec> out;
  out.reserve(coils.size());
  for (const IdentifiedCoil& c : coils) out.push_back(c.coil);
  return out;
}

CoilIdentification IdentifyCoils(const Rig& nominal, const CoilTestAnalysis& a,
                                 const CoilIdentificationOptions& o) {
  const int na = nominal.num_axes(), nc = nominal.num_coils();
  if (a.empirical_G.rows() != na || a.empirical_G.cols() != nc ||
      a.empirical_steps.rows() != na || a.empirical_steps.cols() != nc) {
    throw std::invalid_argument(fmt::format(
        "coil identification: the coil-test analysis is {}x{}, the rig needs {}x{}",
        a.empirical_G.rows(), a.empirical_G.cols(), na, nc));
  }
  // The noise of one empirical gain; a floor keeps noise-free data well posed.
  double sigma = a.predicted_gain_sigma_TpA;
  const double scale = a.empirical_G.cwiseAbs().maxCoeff();
  if (!(sigma > 1e-9 * scale)) sigma = std::max(1e-9 * scale, 1e-15);
  const physics::CoilArrayField array = physics::MakeCoilArray(nominal, o.field);
  CoilIdentification out;
  for (int i = 0; i < nc; ++i) {
    IdentifiedCoil id;
    const CoilSpec& c0 = nominal.coils[static_cast<std::size_t>(i)];
    id.coil = c0;
    id.delta << c0.gain, 0, 0, 0, 0, 0;
    auto* f = new CoilResidual{&array.model(), &nominal, c0, {}, {}, sigma, o.fit_tilt};
    for (int k = 0; k < na; ++k) {
      if (a.empirical_steps(k, i) >= o.min_steps) {
        f->axes.push_back(k);
        f->target.push_back(a.empirical_G(k, i));
      }
    }
    id.used_axes = static_cast<int>(f->axes.size());
    const int n_params = o.fit_tilt ? 6 : 4;
    if (id.used_axes < 2 * n_params) {
      id.message = fmt::format("{} usable axes (need {})", id.used_axes, 2 * n_params);
      delete f;
      ++out.failed;
      out.coils.push_back(id);
      continue;
    }
    ceres::NumericDiffOptions nd;
    nd.relative_step_size = 1e-5;
    auto* cost = new ceres::DynamicNumericDiffCostFunction<CoilResidual, ceres::CENTRAL>(
        f, ceres::TAKE_OWNERSHIP, nd);
    cost->AddParameterBlock(6);
    cost->SetNumResiduals(id.used_axes);
    double p[6] = {c0.gain, 0, 0, 0, 0, 0};
    ceres::Problem problem;
    problem.AddResidualBlock(cost, new ceres::CauchyLoss(o.cauchy_scale), p);
    if (!o.fit_tilt) {
      problem.SetManifold(p, new ceres::SubsetManifold(6, {4, 5}));
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.function_tolerance = 1e-12;
    so.parameter_tolerance = 1e-12;
    so.gradient_tolerance = 1e-14;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    for (int k = 0; k < 6; ++k) id.delta(k) = p[k];
    id.coil = Apply(c0, p);
    // Residual rms (plain, not robustified), in sigmas.
    std::vector<double> r(static_cast<std::size_t>(id.used_axes));
    const double* pp = p;
    (*f)(&pp, r.data());
    double ss = 0.0;
    for (double v : r) ss += v * v;
    id.rms_residual_sigma = std::sqrt(ss / static_cast<double>(id.used_axes));
    // Noise scale the data show, robustly (1.4826 x median |r|: a chip with a post-overload
    // offset must not inflate every sigma), as a variance factor.
    std::vector<double> mag(r.size());
    for (std::size_t k = 0; k < r.size(); ++k) mag[k] = std::abs(r[k]);
    std::nth_element(mag.begin(), mag.begin() + static_cast<long>(mag.size() / 2), mag.end());
    const double robust = 1.4826 * mag[mag.size() / 2];
    const double chi2 = robust * robust;
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{p, p}};
    const bool usable = summary.IsSolutionUsable();
    if (usable && cov.Compute(blocks, &problem)) {
      double c[36];
      cov.GetCovarianceBlockInTangentSpace(p, p, c);
      Eigen::Matrix<double, 6, 6> C = Eigen::Matrix<double, 6, 6>::Zero();
      if (o.fit_tilt) {
        C = Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(c);
      } else {
        C.topLeftCorner<4, 4>() = Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(c);
      }
      id.covariance = C * std::max(1.0, chi2);
      id.sigma = id.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
      id.ok = true;
    } else {
      id.message = usable ? "covariance is rank deficient" : summary.message;
    }
    if (!id.ok) ++out.failed;
    out.coils.push_back(id);
  }
  return out;
}

CoilParameterError CompareCoils(const std::vector<CoilSpec>& model,
                                const std::vector<CoilSpec>& truth) {
  CoilParameterError e;
  const std::size_t n = std::min(model.size(), truth.size());
  double g2 = 0, c2 = 0, t2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dg = model[i].gain / truth[i].gain - 1.0;
    const double dc = (model[i].centre_m - truth[i].centre_m).norm();
    const double dt = Angle(model[i].axis, truth[i].axis);
    g2 += dg * dg;
    c2 += dc * dc;
    t2 += dt * dt;
    e.gain_max = std::max(e.gain_max, std::abs(dg));
    e.centre_max_m = std::max(e.centre_max_m, dc);
    e.tilt_max_rad = std::max(e.tilt_max_rad, dt);
  }
  e.coils = static_cast<int>(n);
  if (n > 0) {
    const double m = static_cast<double>(n);
    e.gain_rms = std::sqrt(g2 / m);
    e.centre_rms_m = std::sqrt(c2 / m);
    e.tilt_rms_rad = std::sqrt(t2 / m);
  }
  return e;
}

CoilParameterError CompareCoils(const CoilIdentification& id,
                                const std::vector<CoilSpec>& truth) {
  CoilParameterError e = CompareCoils(id.Specs(), truth);
  int within = 0;
  for (std::size_t i = 0; i < std::min(id.coils.size(), truth.size()); ++i) {
    const IdentifiedCoil& c = id.coils[i];
    if (!c.ok) continue;
    // Truth in the parameterization of the fit: gain, centre offset (mm), and the tilt as the
    // tangent components of the true axis in the nominal axis' basis.
    const CoilSpec& t = truth[i];
    Eigen::Matrix<double, 6, 1> err;
    err(0) = c.coil.gain - t.gain;
    err.segment<3>(1) = (c.coil.centre_m - t.centre_m) / kMmToM;
    const Eigen::Vector3d dax = c.coil.axis - t.axis;  // small-angle: the tangent difference
    Eigen::Vector3d e1, e2;
    CoilTangentBasis(t.axis, &e1, &e2);
    err(4) = dax.dot(e1) / kMradToRad;
    err(5) = dax.dot(e2) / kMradToRad;
    bool ok = true;
    for (int k = 0; k < 6; ++k) {
      if (c.sigma(k) > 0.0 && std::abs(err(k)) > 3.0 * c.sigma(k)) ok = false;
    }
    within += ok ? 1 : 0;
  }
  e.within_3_sigma = within;
  return e;
}

void SaveIdentifiedCoils(const CoilIdentification& id, const std::string& description,
                         const std::string& path) {
  YAML::Emitter out;
  out << YAML::Comment("magloc identified coils: per coil centre (mm), axis, field gain, 1 sigma");
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << "magloc-coils-1";
  out << YAML::Key << "description" << YAML::Value << description;
  out << YAML::Key << "coils" << YAML::Value << YAML::BeginSeq;
  for (const IdentifiedCoil& c : id.coils) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "centre_mm" << YAML::Value << YAML::Flow << YAML::BeginSeq
        << kMmPerM * c.coil.centre_m.x() << kMmPerM * c.coil.centre_m.y()
        << kMmPerM * c.coil.centre_m.z() << YAML::EndSeq;
    out << YAML::Key << "axis" << YAML::Value << YAML::Flow << YAML::BeginSeq << c.coil.axis.x()
        << c.coil.axis.y() << c.coil.axis.z() << YAML::EndSeq;
    out << YAML::Key << "gain" << YAML::Value << c.coil.gain;
    out << YAML::Key << "sigma" << YAML::Value << YAML::Flow << YAML::BeginSeq;
    for (int k = 0; k < 6; ++k) out << c.sigma(k);
    out << YAML::EndSeq;
    out << YAML::Key << "ok" << YAML::Value << c.ok;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  std::ofstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open for writing");
  f << out.c_str() << "\n";
}

bool IsIdentifiedCoilsFile(const std::string& path) {
  try {
    // The project's reader (bounded, no anchors or aliases); a file it refuses is not one.
    const YAML::Node root = validate::LoadYamlFile(path);
    return root.IsMap() && root["format"] && root["format"].as<std::string>() == "magloc-coils-1";
  } catch (const YAML::Exception&) {
    return false;
  } catch (const io::FileError&) {
    return false;
  }
}

std::vector<CoilSpec> LoadIdentifiedCoils(const std::string& path, const Rig& nominal) {
  YAML::Node root;
  try {
    root = validate::LoadYamlFile(path);  // io::FileError (a std::runtime_error) names the file
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": (file): " + e.msg);
  }
  if (!root.IsMap() || !root["format"] || root["format"].as<std::string>() != "magloc-coils-1") {
    throw std::runtime_error(path + ": format: expected 'magloc-coils-1'");
  }
  const YAML::Node list = root["coils"];
  if (!list || !list.IsSequence() || static_cast<int>(list.size()) != nominal.num_coils()) {
    throw std::runtime_error(fmt::format("{}: coils: expected a list of {} coils (the rig's)", path,
                                         nominal.num_coils()));
  }
  std::vector<CoilSpec> out = nominal.coils;
  for (std::size_t i = 0; i < list.size(); ++i) {
    // "path: coils[i]": every message of this coil begins with it.
    const std::string where = fmt::format("{}: coils[{}]", path, i);
    try {
      const YAML::Node c = list[i];
      const YAML::Node ctr = c["centre_mm"], ax = c["axis"], g = c["gain"];
      if (!ctr || !ctr.IsSequence() || ctr.size() != 3) {
        throw std::runtime_error(where + ".centre_mm: expected [x, y, z]");
      }
      if (!ax || !ax.IsSequence() || ax.size() != 3) {
        throw std::runtime_error(where + ".axis: expected [x, y, z]");
      }
      if (!g) throw std::runtime_error(where + ".gain: missing");
      const Eigen::Vector3d centre(ctr[0].as<double>(), ctr[1].as<double>(), ctr[2].as<double>());
      const Eigen::Vector3d axis(ax[0].as<double>(), ax[1].as<double>(), ax[2].as<double>());
      const double gain = g.as<double>();
      if (!centre.allFinite() || !axis.allFinite() || !(axis.norm() > 0.5) || !(axis.norm() < 1.5)) {
        throw std::runtime_error(where + ": centre must be finite, axis a unit vector");
      }
      if (!std::isfinite(gain) || !(gain > 0.0)) {
        throw std::runtime_error(where + ".gain: must be > 0");
      }
      out[i].centre_m = centre * kMPerMm;
      out[i].axis = axis.normalized();
      out[i].gain = gain;
    } catch (const YAML::Exception& e) {
      throw std::runtime_error(fmt::format("{}: {}", where, e.msg));
    }
  }
  return out;
}

}  // namespace magloc::calib
