// Exact fields of current loops, thin solenoids, thick coils and cylinder magnets; coil arrays,
// the sensor gain matrix G and the wrench matrix A(pose).
#include "magloc/physics/coil_field.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <Eigen/Geometry>

#include "magloc/core/units.h"
#include "magloc/physics/dipole.h"

namespace magloc::physics {

// ---------------------------------------------------------------------------------------------
// Bulirsch's cel (R. Bulirsch, Numer. Math. 13, 305 (1969)), in the form of Derby & Olbert's
// appendix. Converges quadratically (an AGM); the tolerance below is the square root of the
// target accuracy because the last step squares the error.
double Cel(double kc, double p, double a, double b) {
  if (kc == 0.0) return std::numeric_limits<double>::quiet_NaN();
  constexpr double kErrTol = 1e-9;
  double k = std::abs(kc);
  double pp = p;
  double cc = a;
  double ss = b;
  double em = 1.0;
  if (p > 0.0) {
    pp = std::sqrt(p);
    ss = b / pp;
  } else {
    double f = kc * kc;
    double q = 1.0 - f;
    const double g = 1.0 - pp;
    f = f - pp;
    q = q * (ss - a * pp);
    pp = std::sqrt(f / g);
    cc = (a - ss) / g;
    ss = -q / (g * g * pp) + cc * pp;
  }
  double f = cc;
  cc = cc + ss / pp;
  double g = k / pp;
  ss = 2.0 * (ss + f * g);
  pp = g + pp;
  g = em;
  em = k + em;
  double kk = k;
  for (int iter = 0; iter < 64 && std::abs(g - k) > g * kErrTol; ++iter) {
    k = 2.0 * std::sqrt(kk);
    kk = k * em;
    f = cc;
    cc = cc + ss / pp;
    g = kk / pp;
    ss = 2.0 * (ss + f * g);
    pp = g + pp;
    g = em;
    em = k + em;
  }
  return 0.5 * kPi * (ss + cc * em) / (em * (em + pp));
}

// ---------------------------------------------------------------------------------------------
// Loop: with alpha^2 = (a - r)^2 + z^2, beta^2 = (a + r)^2 + z^2, kc = alpha / beta, the
// classical forms (Simpson et al. 2001)
//   B_z = mu0 I / (2 pi alpha^2 beta) [(a^2 - r^2 - z^2) E + alpha^2 K]
//   B_r = mu0 I z / (2 pi alpha^2 beta r) [(a^2 + r^2 + z^2) E - alpha^2 K]
// collapse into single cel integrals (no 1/r, no cancellation between K and E):
//   B_z = mu0 I a cel(kc, 1, a - r, (a + r) kc^2) / (pi alpha^2 beta)
//   B_r = mu0 I a z cel(kc, 1, 1, -kc^2) / (pi alpha^2 beta).
FieldRZ LoopFieldRZ(double radius_m, double current_A, double r_m, double z_m) {
  const double a = radius_m;
  const double r = std::abs(r_m);
  const double alpha2 = (a - r) * (a - r) + z_m * z_m;
  const double beta2 = (a + r) * (a + r) + z_m * z_m;
  const double beta = std::sqrt(beta2);
  const double kc2 = alpha2 / beta2;
  const double kc = std::sqrt(kc2);
  const double pref = kMu0 * current_A * a / (kPi * alpha2 * beta);
  FieldRZ out;
  out.b_z = pref * Cel(kc, 1.0, a - r, (a + r) * kc2);
  out.b_r = pref * z_m * Cel(kc, 1.0, 1.0, -kc2);
  if (r_m < 0.0) out.b_r = -out.b_r;
  return out;
}

// Derby & Olbert (2010), eq. for a finite ideal solenoid of radius a, half-length b.
FieldRZ SolenoidFieldRZ(double radius_m, double half_length_m, double sheet_current_Apm,
                        double r_m, double z_m) {
  const double a = radius_m;
  const double r = std::abs(r_m);
  const double b0 = kMu0 * sheet_current_Apm / kPi;
  const double zp = z_m + half_length_m;
  const double zm = z_m - half_length_m;
  const double apr = a + r;
  const double amr = a - r;
  const double dp = std::sqrt(zp * zp + apr * apr);
  const double dm = std::sqrt(zm * zm + apr * apr);
  const double alpha_p = a / dp;
  const double alpha_m = a / dm;
  const double beta_p = zp / dp;
  const double beta_m = zm / dm;
  const double gamma = amr / apr;
  const double kp = std::sqrt((zp * zp + amr * amr) / (zp * zp + apr * apr));
  const double km = std::sqrt((zm * zm + amr * amr) / (zm * zm + apr * apr));
  const double g2 = gamma * gamma;
  FieldRZ out;
  out.b_r = b0 * (alpha_p * Cel(kp, 1.0, 1.0, -1.0) - alpha_m * Cel(km, 1.0, 1.0, -1.0));
  out.b_z = b0 * a / apr *
            (beta_p * Cel(kp, g2, 1.0, gamma) - beta_m * Cel(km, g2, 1.0, gamma));
  if (r_m < 0.0) out.b_r = -out.b_r;
  return out;
}

// ---------------------------------------------------------------------------------------------
CoilGeometry CoilGeometry::From(const CoilSpec& spec) {
  CoilGeometry g;
  g.inner_radius_m = spec.inner_radius_m;
  g.outer_radius_m = spec.outer_radius_m;
  g.height_m = spec.height_m;
  g.turns = spec.turns;
  return g;
}

double CoilGeometry::TurnDensity_pm2() const {
  return turns / ((outer_radius_m - inner_radius_m) * height_m);
}

double CoilGeometry::MomentPerAmp_Am2() const {
  const double r1 = inner_radius_m;
  const double r2 = outer_radius_m;
  return turns * kPi * (r1 * r1 + r1 * r2 + r2 * r2) / 3.0;
}

bool CoilGeometry::InWinding(double r_m, double z_m) const {
  const double r = std::abs(r_m);
  return r >= inner_radius_m && r <= outer_radius_m && std::abs(z_m) <= 0.5 * height_m;
}

double CoilGeometry::DistanceToWinding(double r_m, double z_m) const {
  const double r = std::abs(r_m);
  const double dr = std::max({inner_radius_m - r, 0.0, r - outer_radius_m});
  const double dz = std::max(std::abs(z_m) - 0.5 * height_m, 0.0);
  return std::hypot(dr, dz);
}

bool CoilGeometry::SameAs(const CoilGeometry& o, double tol_m) const {
  return std::abs(inner_radius_m - o.inner_radius_m) <= tol_m &&
         std::abs(outer_radius_m - o.outer_radius_m) <= tol_m &&
         std::abs(height_m - o.height_m) <= tol_m && turns == o.turns;
}

// ---------------------------------------------------------------------------------------------
namespace {

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n, Golub-free; exact to ~1e-16).
void GaussLegendre(int n, std::vector<double>* x, std::vector<double>* w) {
  x->assign(static_cast<std::size_t>(n), 0.0);
  w->assign(static_cast<std::size_t>(n), 0.0);
  for (int i = 0; i < (n + 1) / 2; ++i) {
    double t = std::cos(kPi * (i + 0.75) / (n + 0.5));
    double dp = 1.0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1.0;
      double p1 = t;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1.0) * t * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      if (n == 1) {
        p1 = t;
        p0 = 1.0;
      }
      dp = n * (t * p1 - p0) / (t * t - 1.0);
      const double dt = p1 / dp;
      t -= dt;
      if (std::abs(dt) < 1e-16) break;
    }
    // Recompute the derivative at the converged node.
    double p0 = 1.0;
    double p1 = t;
    for (int k = 2; k <= n; ++k) {
      const double p2 = ((2.0 * k - 1.0) * t * p1 - (k - 1.0) * p0) / k;
      p0 = p1;
      p1 = p2;
    }
    dp = (n == 1) ? 1.0 : n * (t * p1 - p0) / (t * t - 1.0);
    const double wi = 2.0 / ((1.0 - t * t) * dp * dp);
    (*x)[static_cast<std::size_t>(i)] = -t;
    (*x)[static_cast<std::size_t>(n - 1 - i)] = t;
    (*w)[static_cast<std::size_t>(i)] = wi;
    (*w)[static_cast<std::size_t>(n - 1 - i)] = wi;
  }
  if (n % 2 == 1) (*x)[static_cast<std::size_t>(n / 2)] = 0.0;
}

constexpr int kMaxPanels = 64;

}  // namespace

ThickCoilExact::ThickCoilExact(const CoilGeometry& geometry, int radial_nodes, int axial_nodes)
    : geometry_(geometry) {
  (void)axial_nodes;
  if (!(geometry.inner_radius_m > 0.0) || !(geometry.outer_radius_m > geometry.inner_radius_m) ||
      !(geometry.height_m > 0.0) || geometry.turns <= 0) {
    throw std::invalid_argument("ThickCoilExact: need 0 < inner radius < outer radius, height > 0, turns > 0");
  }
  if (radial_nodes < 1 || radial_nodes > 128) {
    throw std::invalid_argument("ThickCoilExact: radial_nodes must be in [1, 128]");
  }
  GaussLegendre(radial_nodes, &r_nodes_, &r_weights_);
  GaussLegendre(std::max(4, (radial_nodes + 1) / 2), &far_nodes_, &far_weights_);
}

FieldRZ ThickCoilExact::FieldPerAmp(double r_m, double z_m) const {
  return FieldPerAmpWithGradient(r_m, z_m, nullptr);
}

FieldRZ ThickCoilExact::FieldPerAmpWithGradient(double r_m, double z_m,
                                                Eigen::Matrix2d* J) const {
  const double r = std::abs(r_m);
  const double r1 = geometry_.inner_radius_m;
  const double r2 = geometry_.outer_radius_m;
  const double b = 0.5 * geometry_.height_m;
  const double density = geometry_.TurnDensity_pm2();  // A/m^2 per A
  // Radial breakpoints: [R1, R2], split at R' = r when the point lies inside the winding (the
  // integrand jumps there: the point crosses the solenoid sheet of radius r). Each piece is cut
  // into uniform panels no longer than the distance to the nearest singularity of the integrand
  // (the winding when outside it; the end-face rims at R' = r when inside).
  const bool inside = geometry_.InWinding(r, z_m);
  double breaks[3] = {r1, r2, r2};
  int pieces = 1;
  double d = geometry_.DistanceToWinding(r, z_m);
  if (inside) {
    if (r > r1 && r < r2) {
      breaks[1] = r;
      pieces = 2;
    }
    d = b - std::abs(z_m);
  }
  double br = 0.0;
  double bz = 0.0;
  double dbr_dz = 0.0;
  double dbz_dz = 0.0;
  // Far from the winding (d >= 2 (R2 - R1)) the integrand's nearest singularity is at
  // normalized distance >= 4 from the interval: the half-size rule converges to < 1e-14.
  const bool far = !inside && d >= 2.0 * (r2 - r1);
  const std::vector<double>& xs = far ? far_nodes_ : r_nodes_;
  const std::vector<double>& ws = far ? far_weights_ : r_weights_;
  const std::size_t n = xs.size();
  for (int piece = 0; piece < pieces; ++piece) {
    const double lo_piece = breaks[piece];
    const double len = breaks[piece + 1] - lo_piece;
    int panels = 1;
    if (d < len) {
      panels = d > 0.0 ? static_cast<int>(std::ceil(len / d)) : kMaxPanels;
      panels = std::min(panels, kMaxPanels);
    }
    const double h = len / panels;
    for (int p = 0; p < panels; ++p) {
      const double mid = lo_piece + (p + 0.5) * h;
      for (std::size_t i = 0; i < n; ++i) {
        const double rr = mid + 0.5 * h * xs[i];
        const double w = 0.5 * h * ws[i] * density;
        const FieldRZ s = SolenoidFieldRZ(rr, b, w, r, z_m);
        br += s.b_r;
        bz += s.b_z;
        if (J != nullptr) {
          const FieldRZ top = LoopFieldRZ(rr, w, r, z_m - b);     // face z' = +b
          const FieldRZ bottom = LoopFieldRZ(rr, w, r, z_m + b);  // face z' = -b
          dbr_dz += bottom.b_r - top.b_r;
          dbz_dz += bottom.b_z - top.b_z;
        }
      }
    }
  }
  if (J != nullptr) {
    // div B = 0: dbr/dr + br/r + dbz/dz = 0; on the axis br/r -> dbr/dr.
    constexpr double kAxisR = 1e-12;
    const double dbr_dr = r > kAxisR ? -dbz_dz - br / r : -0.5 * dbz_dz;
    // (curl B)_phi = dbr/dz - dbz/dr = mu0 J_phi (non-zero only inside the winding).
    const double j_phi = inside ? density : 0.0;
    const double dbz_dr = r > kAxisR ? dbr_dz - kMu0 * j_phi : 0.0;
    (*J)(0, 0) = dbr_dr;
    (*J)(0, 1) = r > kAxisR ? dbr_dz : 0.0;
    (*J)(1, 0) = dbz_dr;
    (*J)(1, 1) = dbz_dz;
  }
  FieldRZ out;
  out.b_r = r > 0.0 ? br : 0.0;
  out.b_z = bz;
  if (r_m < 0.0) {
    out.b_r = -out.b_r;
    if (J != nullptr) {
      (*J)(0, 1) = -(*J)(0, 1);
      (*J)(1, 0) = -(*J)(1, 0);
    }
  }
  return out;
}

std::string ThickCoilExact::Describe() const {
  std::ostringstream s;
  s << "exact thick coil (ID " << 2e3 * geometry_.inner_radius_m << " mm, OD "
    << 2e3 * geometry_.outer_radius_m << " mm, H " << 1e3 * geometry_.height_m << " mm, "
    << geometry_.turns << " turns; closed-form solenoids, " << r_nodes_.size()
    << "-node Gauss-Legendre panels over the radius)";
  return s.str();
}

// ---------------------------------------------------------------------------------------------
CoilArrayField::CoilArrayField(std::vector<CoilSpec> coils,
                               std::shared_ptr<const CoilFieldModel> model)
    : coils_(std::move(coils)), model_(std::move(model)) {
  if (model_ == nullptr) throw std::invalid_argument("CoilArrayField: null model");
  for (CoilSpec& c : coils_) {
    const double n = c.axis.norm();
    if (!(n > 0.0) || !std::isfinite(n)) {
      throw std::invalid_argument("CoilArrayField: coil axis must be a non-zero vector");
    }
    c.axis /= n;
  }
}

namespace {

struct LocalPoint {
  double r;
  double z;
  Eigen::Vector3d e_r;  // unit radial direction (arbitrary perpendicular on the axis)
};

LocalPoint ToLocal(const CoilSpec& c, const Eigen::Vector3d& at_m) {
  const Eigen::Vector3d P = at_m - c.centre_m;
  LocalPoint lp;
  lp.z = P.dot(c.axis);
  const Eigen::Vector3d rho = P - lp.z * c.axis;
  lp.r = rho.norm();
  if (lp.r > 0.0) {
    lp.e_r = rho / lp.r;
  } else {
    lp.e_r = c.axis.unitOrthogonal();
  }
  return lp;
}

}  // namespace

Eigen::Vector3d CoilArrayField::FieldPerAmp(int i, const Eigen::Vector3d& at_m) const {
  const CoilSpec& c = coils_[static_cast<std::size_t>(i)];
  const LocalPoint lp = ToLocal(c, at_m);
  const FieldRZ f = model_->FieldPerAmp(lp.r, lp.z);
  return c.gain * (f.b_r * lp.e_r + f.b_z * c.axis);
}

Eigen::Vector3d CoilArrayField::FieldPerAmpWithGradient(int i, const Eigen::Vector3d& at_m,
                                                        Eigen::Matrix3d* gradient) const {
  const CoilSpec& c = coils_[static_cast<std::size_t>(i)];
  const LocalPoint lp = ToLocal(c, at_m);
  Eigen::Matrix2d J;
  const FieldRZ f = model_->FieldPerAmpWithGradient(lp.r, lp.z, &J);
  if (gradient != nullptr) {
    // B = b_r e_r + b_z a;  d e_r / dx = (I - a a^T - e_r e_r^T) / r.
    constexpr double kAxisR = 1e-12;
    const double br_over_r = lp.r > kAxisR ? f.b_r / lp.r : J(0, 0);
    const Eigen::Vector3d& e = lp.e_r;
    const Eigen::Vector3d& a = c.axis;
    const Eigen::Matrix3d perp = Eigen::Matrix3d::Identity() - a * a.transpose() -
                                 e * e.transpose();
    *gradient = c.gain * (J(0, 0) * e * e.transpose() + J(0, 1) * e * a.transpose() +
                          br_over_r * perp + J(1, 0) * a * e.transpose() +
                          J(1, 1) * a * a.transpose());
  }
  return c.gain * (f.b_r * lp.e_r + f.b_z * c.axis);
}

Eigen::Vector3d CoilArrayField::Field(const Eigen::VectorXd& currents_A,
                                      const Eigen::Vector3d& at_m) const {
  if (currents_A.size() != num_coils()) {
    throw std::invalid_argument("CoilArrayField::Field: currents size != number of coils");
  }
  Eigen::Vector3d B = Eigen::Vector3d::Zero();
  for (int i = 0; i < num_coils(); ++i) {
    if (currents_A[i] != 0.0) B += currents_A[i] * FieldPerAmp(i, at_m);
  }
  return B;
}

// ---------------------------------------------------------------------------------------------
namespace {

std::mutex g_model_mutex;

using GeometryKey = std::tuple<double, double, double, int, int>;

GeometryKey KeyOf(const CoilGeometry& g, CoilModelKind kind) {
  return {g.inner_radius_m, g.outer_radius_m, g.height_m, g.turns, static_cast<int>(kind)};
}

}  // namespace

std::shared_ptr<const CoilFieldModel> SharedCoilModel(const CoilGeometry& geometry,
                                                      CoilModelKind kind) {
  static std::map<GeometryKey, std::shared_ptr<const CoilFieldModel>> cache;
  std::lock_guard<std::mutex> lock(g_model_mutex);
  const GeometryKey key = KeyOf(geometry, kind);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  std::shared_ptr<const CoilFieldModel> model;
  if (kind == CoilModelKind::kTable) {
    const std::string path = CoilFieldTable::DefaultPath();
    std::shared_ptr<const CoilFieldTable> table;
    if (std::ifstream(path).good()) table = CoilFieldTable::Load(path);
    if (table != nullptr && table->geometry().SameAs(geometry)) {
      model = table;
    } else {
      // No table for this winding: the exact evaluator (same answers, slower). Reuse the cached
      // exact model if there is one.
      const GeometryKey exact_key = KeyOf(geometry, CoilModelKind::kExact);
      auto e = cache.find(exact_key);
      if (e != cache.end()) {
        model = e->second;
      } else {
        model = std::make_shared<ThickCoilExact>(geometry);
        cache[exact_key] = model;
      }
    }
  } else {
    model = std::make_shared<ThickCoilExact>(geometry);
  }
  cache[key] = model;
  return model;
}

CoilArrayField MakeCoilArray(const Rig& rig, CoilModelKind kind) {
  if (rig.coils.empty()) throw std::runtime_error("MakeCoilArray: the rig has no coils");
  const CoilGeometry g = CoilGeometry::From(rig.coils.front());
  for (std::size_t i = 1; i < rig.coils.size(); ++i) {
    if (!CoilGeometry::From(rig.coils[i]).SameAs(g)) {
      throw std::runtime_error("MakeCoilArray: coil " + std::to_string(i) +
                               " has a different winding from coil 0 (one coil type per rig)");
    }
  }
  return CoilArrayField(rig.coils, SharedCoilModel(g, kind));
}

Eigen::MatrixXd GainMatrix(const Rig& rig, const CoilArrayField& coils) {
  Eigen::MatrixXd G(rig.num_axes(), coils.num_coils());
  for (int s = 0; s < rig.num_sensors(); ++s) {
    const SensorSite& site = rig.sensors[static_cast<std::size_t>(s)];
    for (int i = 0; i < coils.num_coils(); ++i) {
      const Eigen::Vector3d b = coils.FieldPerAmp(i, site.position_m);
      G.block<3, 1>(3 * s, i) = site.axes * b;
    }
  }
  return G;
}

Eigen::Matrix<double, 6, Eigen::Dynamic> WrenchMatrix(const CoilArrayField& coils,
                                                      const MagnetPose& pose, double moment_Am2) {
  Eigen::Matrix<double, 6, Eigen::Dynamic> A(6, coils.num_coils());
  const Eigen::Vector3d m = moment_Am2 * pose.direction.normalized();
  for (int i = 0; i < coils.num_coils(); ++i) {
    Eigen::Matrix3d grad;
    const Eigen::Vector3d b = coils.FieldPerAmpWithGradient(i, pose.position_m, &grad);
    // F = grad(m . B) = (dB/dx)^T m;  T = m x B.
    A.block<3, 1>(0, i) = grad.transpose() * m;
    A.block<3, 1>(3, i) = m.cross(b);
  }
  return A;
}

// ---------------------------------------------------------------------------------------------
Eigen::Vector3d CylinderMagnetField(const MagnetSpec& magnet, const MagnetPose& pose,
                                    const Eigen::Vector3d& at_m) {
  const Eigen::Vector3d u = pose.direction.normalized();
  const Eigen::Vector3d P = at_m - pose.position_m;
  const double z = P.dot(u);
  const Eigen::Vector3d rho = P - z * u;
  const double r = rho.norm();
  // Surface current K = M x n = (B_r / mu0) phi-hat on the curved surface: a thin solenoid.
  const FieldRZ f = SolenoidFieldRZ(0.5 * magnet.diameter_m, 0.5 * magnet.length_m,
                                    magnet.remanence_T / kMu0, r, z);
  Eigen::Vector3d B = f.b_z * u;
  if (r > 0.0) B += f.b_r * (rho / r);
  return B;
}

bool InsideCylinderMagnet(const MagnetSpec& magnet, const MagnetPose& pose,
                          const Eigen::Vector3d& at_m) {
  const Eigen::Vector3d u = pose.direction.normalized();
  const Eigen::Vector3d P = at_m - pose.position_m;
  const double z = P.dot(u);
  const double r = (P - z * u).norm();
  return std::abs(z) <= 0.5 * magnet.length_m && r <= 0.5 * magnet.diameter_m;
}

bool InsideCoilWinding(const CoilSpec& coil, const Eigen::Vector3d& at_m) {
  const Eigen::Vector3d a = coil.axis.normalized();
  const Eigen::Vector3d P = at_m - coil.centre_m;
  const double z = P.dot(a);
  const double r = (P - z * a).norm();
  return CoilGeometry::From(coil).InWinding(r, z);
}

}  // namespace magloc::physics
