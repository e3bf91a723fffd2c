// The coil field table: generation (used by tools/gen_coil_table) and runtime interpolation.
//
// Per node (r_i = i h, z_j = j h, z >= 0) the table stores, for f in {b_r, b_z}, the value f,
// df/dr, df/dz and d2f/drdz. The runtime interpolates each component with the bicubic Hermite
// patch of its cell: C1 across cells (value and gradient continuous), O(h^4) value error. The
// field is mirrored to z < 0 (b_r odd, b_z even). Outside the grid the exact evaluator is used
// up to 1 m from the coil centre and a point dipole of the coil's moment beyond.
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::physics {

namespace {
constexpr int kColumns = 8;
constexpr double kDipoleBeyond_m = 1.0;
constexpr const char* kColumnNames = "br dbr_dr dbr_dz d2br_drdz bz dbz_dr dbz_dz d2bz_drdz";

std::string Num17(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}
}  // namespace

struct CoilFieldTable::Impl {
  CoilGeometry geometry;
  CoilTableGrid grid;
  int nr = 0;
  int nz = 0;
  double inv_step = 0.0;
  std::vector<double> data;  // (j * nr + i) * 8 + column
  std::string origin;
  std::shared_ptr<const ThickCoilExact> exact;
  double moment_per_amp = 0.0;
};

std::string GenerateCoilTableText(const CoilGeometry& geometry, const CoilTableGrid& grid) {
  const ThickCoilExact exact(geometry, 16);
  const int nr = static_cast<int>(std::lround(grid.r_max_m / grid.step_m)) + 1;
  const int nz = static_cast<int>(std::lround(grid.z_max_m / grid.step_m)) + 1;
  std::string out;
  out.reserve(static_cast<std::size_t>(nr) * nz * 140 + 2048);
  out += "# magloc coil field table: the axisymmetric field per ampere of one thick coil in its\n";
  out += "# local frame (origin at the winding centre, z along the coil axis, r >= 0).\n";
  out += "# Regenerate (byte-identical): build/bin/gen_coil_table --out models/coil_table.txt\n";
  out += "# Values from ThickCoilExact; d2/drdz by central differences (dz = 1e-5 m) of the\n";
  out += "# exact gradient. Only z >= 0 is stored: b_r is odd and b_z even in z.\n";
  out += "format magloc_coil_table 1\n";
  out += std::string("generator ") + kCoilTableGeneratorVersion + "\n";
  out += "model " + exact.Describe() + "\n";
  out += "units length=m field=T/A gradient=T/(A*m) cross=T/(A*m^2)\n";
  out += "geometry inner_radius_m=" + Num17(geometry.inner_radius_m) +
         " outer_radius_m=" + Num17(geometry.outer_radius_m) +
         " height_m=" + Num17(geometry.height_m) + " turns=" + std::to_string(geometry.turns) +
         "\n";
  out += "grid step_m=" + Num17(grid.step_m) + " nr=" + std::to_string(nr) +
         " nz=" + std::to_string(nz) + " r_max_m=" + Num17((nr - 1) * grid.step_m) +
         " z_max_m=" + Num17((nz - 1) * grid.step_m) + "\n";
  out += "order z-major: data line j*nr+i is r = i*step_m, z = j*step_m\n";
  out += std::string("columns ") + kColumnNames + "\n";
  out += "data\n";
  constexpr double kDz = 1e-5;
  char buf[256];
  for (int j = 0; j < nz; ++j) {
    const double z = j * grid.step_m;
    for (int i = 0; i < nr; ++i) {
      const double r = i * grid.step_m;
      Eigen::Matrix2d J;
      Eigen::Matrix2d Jp;
      Eigen::Matrix2d Jm;
      const FieldRZ f = exact.FieldPerAmpWithGradient(r, z, &J);
      exact.FieldPerAmpWithGradient(r, z + kDz, &Jp);
      exact.FieldPerAmpWithGradient(r, z - kDz, &Jm);
      const double br_rz = (Jp(0, 0) - Jm(0, 0)) / (2.0 * kDz);
      const double bz_rz = (Jp(1, 0) - Jm(1, 0)) / (2.0 * kDz);
      // On z = 0, b_r and db_z/dz vanish by symmetry; write exact zeros.
      const double br = j == 0 ? 0.0 : f.b_r;
      const double br_r = j == 0 ? 0.0 : J(0, 0);
      const double bz_z = j == 0 ? 0.0 : J(1, 1);
      const double bz_rz_w = j == 0 ? 0.0 : bz_rz;
      const double br_rz_w = br_rz;
      std::snprintf(buf, sizeof(buf), "%.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e\n", br, br_r,
                    J(0, 1), br_rz_w, f.b_z, J(1, 0), bz_z, bz_rz_w);
      out += buf;
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
namespace {

[[noreturn]] void Fail(const std::string& origin, const std::string& what) {
  throw std::runtime_error(origin + ": " + what);
}

// "key=value" pairs after the first word of a header line.
std::map<std::string, std::string> KeyValues(const std::string& line) {
  std::map<std::string, std::string> kv;
  std::istringstream s(line);
  std::string word;
  s >> word;
  while (s >> word) {
    const auto eq = word.find('=');
    if (eq != std::string::npos) kv[word.substr(0, eq)] = word.substr(eq + 1);
  }
  return kv;
}

double NumberOf(const std::map<std::string, std::string>& kv, const std::string& key,
                const std::string& origin, const std::string& line_name) {
  auto it = kv.find(key);
  if (it == kv.end()) Fail(origin, line_name + ": missing " + key);
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(it->second.c_str(), &end);
  if (end == it->second.c_str() || *end != '\0' || errno != 0 || !std::isfinite(v)) {
    Fail(origin, line_name + ": " + key + ": not a number: '" + it->second + "'");
  }
  return v;
}

}  // namespace

std::shared_ptr<const CoilFieldTable> CoilFieldTable::Parse(const std::string& text,
                                                           const std::string& origin) {
  auto impl = std::make_shared<Impl>();
  impl->origin = origin;
  std::size_t pos = 0;
  bool have_format = false;
  bool have_geometry = false;
  bool have_grid = false;
  bool have_data = false;
  int line_no = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    const std::string word = line.substr(0, line.find(' '));
    const std::string where = "line " + std::to_string(line_no);
    if (word == "format") {
      if (line != "format magloc_coil_table 1") {
        Fail(origin, where + ": unsupported format '" + line + "' (expected 'format magloc_coil_table 1')");
      }
      have_format = true;
    } else if (word == "geometry") {
      const auto kv = KeyValues(line);
      impl->geometry.inner_radius_m = NumberOf(kv, "inner_radius_m", origin, where);
      impl->geometry.outer_radius_m = NumberOf(kv, "outer_radius_m", origin, where);
      impl->geometry.height_m = NumberOf(kv, "height_m", origin, where);
      impl->geometry.turns = static_cast<int>(NumberOf(kv, "turns", origin, where));
      if (!(impl->geometry.inner_radius_m > 0.0) ||
          !(impl->geometry.outer_radius_m > impl->geometry.inner_radius_m) ||
          !(impl->geometry.height_m > 0.0) || impl->geometry.turns <= 0) {
        Fail(origin, where + ": geometry: need 0 < inner < outer radius, height > 0, turns > 0");
      }
      have_geometry = true;
    } else if (word == "grid") {
      const auto kv = KeyValues(line);
      impl->grid.step_m = NumberOf(kv, "step_m", origin, where);
      const double nr = NumberOf(kv, "nr", origin, where);
      const double nz = NumberOf(kv, "nz", origin, where);
      if (!(impl->grid.step_m > 0.0) || nr < 2 || nz < 2 || nr > 1e5 || nz > 1e5 ||
          nr * nz > 5e7) {
        Fail(origin, where + ": grid: need step_m > 0 and 2 <= nr, nz (and a sane size)");
      }
      impl->nr = static_cast<int>(nr);
      impl->nz = static_cast<int>(nz);
      impl->grid.r_max_m = (impl->nr - 1) * impl->grid.step_m;
      impl->grid.z_max_m = (impl->nz - 1) * impl->grid.step_m;
      impl->inv_step = 1.0 / impl->grid.step_m;
      have_grid = true;
    } else if (word == "columns") {
      if (line != std::string("columns ") + kColumnNames) {
        Fail(origin, where + ": columns: expected '" + std::string(kColumnNames) + "'");
      }
    } else if (word == "data") {
      have_data = true;
      break;
    }
    // Other header lines (generator, model, units, order) are informational.
  }
  if (!have_format) Fail(origin, "missing 'format magloc_coil_table 1' line (not a coil table?)");
  if (!have_geometry) Fail(origin, "missing 'geometry' line");
  if (!have_grid) Fail(origin, "missing 'grid' line");
  if (!have_data) Fail(origin, "missing 'data' line");
  const std::size_t count = static_cast<std::size_t>(impl->nr) * impl->nz * kColumns;
  impl->data.resize(count);
  const char* p = text.c_str() + std::min(pos, text.size());
  for (std::size_t k = 0; k < count; ++k) {
    char* end = nullptr;
    const double v = std::strtod(p, &end);
    if (end == p) {
      Fail(origin, "data: expected " + std::to_string(count / kColumns) + " rows of " +
                       std::to_string(kColumns) + " numbers, ran out (or bad number) at row " +
                       std::to_string(k / kColumns + 1));
    }
    if (!std::isfinite(v)) {
      Fail(origin, "data: non-finite value at row " + std::to_string(k / kColumns + 1));
    }
    impl->data[k] = v;
    p = end;
  }
  while (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t') ++p;
  if (*p != '\0') Fail(origin, "data: more values than nr*nz rows");
  impl->exact = std::make_shared<ThickCoilExact>(impl->geometry);
  impl->moment_per_amp = impl->geometry.MomentPerAmp_Am2();
  return std::make_shared<CoilFieldTable>(impl);
}

std::shared_ptr<const CoilFieldTable> CoilFieldTable::Load(const std::string& path) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const CoilFieldTable>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(path);
  if (it != cache.end()) return it->second;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open coil table");
  std::ostringstream buf;
  buf << in.rdbuf();
  auto table = Parse(buf.str(), path);
  cache[path] = table;
  return table;
}

std::string CoilFieldTable::DefaultPath() { return ModelsDir() + "/coil_table.txt"; }

CoilFieldTable::CoilFieldTable(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

const CoilGeometry& CoilFieldTable::geometry() const { return impl_->geometry; }
const CoilTableGrid& CoilFieldTable::grid() const { return impl_->grid; }

bool CoilFieldTable::InGrid(double r_m, double z_m) const {
  return std::abs(r_m) <= impl_->grid.r_max_m && std::abs(z_m) <= impl_->grid.z_max_m;
}

FieldRZ CoilFieldTable::FieldPerAmp(double r_m, double z_m) const {
  return FieldPerAmpWithGradient(r_m, z_m, nullptr);
}

FieldRZ CoilFieldTable::FieldPerAmpWithGradient(double r_m, double z_m,
                                                Eigen::Matrix2d* J) const {
  const Impl& t = *impl_;
  const double r = std::abs(r_m);
  const double za = std::abs(z_m);
  FieldRZ out;
  if (!(r <= t.grid.r_max_m && za <= t.grid.z_max_m)) {
    if (std::hypot(r, z_m) <= kDipoleBeyond_m || !std::isfinite(r) || !std::isfinite(z_m)) {
      out = t.exact->FieldPerAmpWithGradient(r, z_m, J);
    } else {
      const Eigen::Vector3d at(r, 0.0, z_m);
      const Eigen::Vector3d m(0.0, 0.0, t.moment_per_amp);
      const Eigen::Vector3d b = DipoleField(m, Eigen::Vector3d::Zero(), at);
      out.b_r = b.x();
      out.b_z = b.z();
      if (J != nullptr) {
        const Eigen::Matrix3d g = DipoleFieldGradient(m, Eigen::Vector3d::Zero(), at);
        (*J) << g(0, 0), g(0, 2), g(2, 0), g(2, 2);
      }
    }
    if (r_m < 0.0) {
      out.b_r = -out.b_r;
      if (J != nullptr) {
        (*J)(0, 1) = -(*J)(0, 1);
        (*J)(1, 0) = -(*J)(1, 0);
      }
    }
    return out;
  }
  const double h = t.grid.step_m;
  const double x = r * t.inv_step;
  const double y = za * t.inv_step;
  int i = static_cast<int>(x);
  int j = static_cast<int>(y);
  i = std::min(std::max(i, 0), t.nr - 2);
  j = std::min(std::max(j, 0), t.nz - 2);
  const double u = x - i;
  const double v = y - j;
  // Hermite basis on [0, 1]: value weights for (f0, h f0', f1, h f1') and their derivatives.
  const auto basis = [h](double s, std::array<double, 4>* w, std::array<double, 4>* dw) {
    const double s2 = s * s;
    const double s3 = s2 * s;
    (*w)[0] = 2 * s3 - 3 * s2 + 1;
    (*w)[1] = h * (s3 - 2 * s2 + s);
    (*w)[2] = -2 * s3 + 3 * s2;
    (*w)[3] = h * (s3 - s2);
    (*dw)[0] = (6 * s2 - 6 * s) / h;
    (*dw)[1] = 3 * s2 - 4 * s + 1;
    (*dw)[2] = (-6 * s2 + 6 * s) / h;
    (*dw)[3] = 3 * s2 - 2 * s;
  };
  std::array<double, 4> wr;
  std::array<double, 4> dwr;
  std::array<double, 4> wz;
  std::array<double, 4> dwz;
  basis(u, &wr, &dwr);
  basis(v, &wz, &dwz);
  double val[2] = {0.0, 0.0};
  double dr[2] = {0.0, 0.0};
  double dz[2] = {0.0, 0.0};
  for (int cj = 0; cj < 2; ++cj) {
    for (int ci = 0; ci < 2; ++ci) {
      const double* n =
          &t.data[(static_cast<std::size_t>(j + cj) * t.nr + (i + ci)) * kColumns];
      const double ar = wr[2 * ci];
      const double br = wr[2 * ci + 1];
      const double dar = dwr[2 * ci];
      const double dbr = dwr[2 * ci + 1];
      const double az = wz[2 * cj];
      const double bz = wz[2 * cj + 1];
      const double daz = dwz[2 * cj];
      const double dbz = dwz[2 * cj + 1];
      for (int c = 0; c < 2; ++c) {
        const double f = n[4 * c];
        const double fr = n[4 * c + 1];
        const double fz = n[4 * c + 2];
        const double frz = n[4 * c + 3];
        val[c] += ar * az * f + br * az * fr + ar * bz * fz + br * bz * frz;
        if (J != nullptr) {
          dr[c] += dar * az * f + dbr * az * fr + dar * bz * fz + dbr * bz * frz;
          dz[c] += ar * daz * f + br * daz * fr + ar * dbz * fz + br * dbz * frz;
        }
      }
    }
  }
  // Mirror to z < 0 (b_r odd, b_z even) and r < 0 (b_r odd).
  const double sz = z_m < 0.0 ? -1.0 : 1.0;
  const double sr = r_m < 0.0 ? -1.0 : 1.0;
  out.b_r = sr * sz * val[0];
  out.b_z = val[1];
  if (J != nullptr) {
    (*J)(0, 0) = sz * dr[0];
    (*J)(0, 1) = sr * dz[0];
    (*J)(1, 0) = sr * dr[1];
    (*J)(1, 1) = sz * dz[1];
  }
  return out;
}

std::string CoilFieldTable::Describe() const {
  std::ostringstream s;
  s << "coil table " << impl_->origin << " (" << impl_->nr << " x " << impl_->nz << " nodes, "
    << impl_->grid.step_m * 1e3 << " mm, r <= " << impl_->grid.r_max_m * 1e3
    << " mm, |z| <= " << impl_->grid.z_max_m * 1e3
    << " mm; bicubic Hermite; exact evaluator outside)";
  return s.str();
}

}  // namespace magloc::physics
