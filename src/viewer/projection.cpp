#include "magloc/viewer/projection.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <functional>

#include "magloc/core/units.h"

namespace magloc::viewer {

const char* ViewTitle(View view) {
  switch (view) {
    case View::kXY: return "XY (top)";
    case View::kXZ: return "XZ (front)";
    case View::kYZ: return "YZ (side)";
  }
  return "?";
}

const char* HorizontalAxisName(View view) { return view == View::kYZ ? "y" : "x"; }
const char* VerticalAxisName(View view) { return view == View::kXY ? "y" : "z"; }

Eigen::Vector2d ToPlane(View view, const Eigen::Vector3d& p) {
  switch (view) {
    case View::kXY: return {p.x(), p.y()};
    case View::kXZ: return {p.x(), p.z()};
    case View::kYZ: return {p.y(), p.z()};
  }
  return Eigen::Vector2d::Zero();
}

double Depth(View view, const Eigen::Vector3d& p) {
  switch (view) {
    case View::kXY: return p.z();
    case View::kXZ: return -p.y();
    case View::kYZ: return p.x();
  }
  return 0.0;
}

Eigen::Vector2d Panel::ToPixel(const Eigen::Vector3d& p_mm) const {
  const Eigen::Vector2d hv = ToPlane(view, p_mm);
  return {rect.x + 0.5 * rect.width + (hv.x() - centre_mm.x()) * px_per_mm,
          rect.y + 0.5 * rect.height - (hv.y() - centre_mm.y()) * px_per_mm};
}

Eigen::Vector2d Panel::ToPixelOffset(const Eigen::Vector3d& d_mm) const {
  const Eigen::Vector2d hv = ToPlane(view, d_mm);
  return {hv.x() * px_per_mm, -hv.y() * px_per_mm};
}

Eigen::Vector2d Panel::ToPlaneMm(const Eigen::Vector2d& px) const {
  return {centre_mm.x() + (px.x() - rect.x - 0.5 * rect.width) / px_per_mm,
          centre_mm.y() - (px.y() - rect.y - 0.5 * rect.height) / px_per_mm};
}

SceneBounds BoundsOfRig(const Rig& rig, double margin_mm) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-1e300);
  auto grow = [&](const Eigen::Vector3d& p_mm) {
    lo = lo.cwiseMin(p_mm);
    hi = hi.cwiseMax(p_mm);
  };
  for (const SensorSite& s : rig.sensors) grow(s.position_m * kMmPerM);
  for (const CoilSpec& c : rig.coils) {
    // Bounding box of the coil cylinder (axis assumed close to z; a tilted coil still fits in
    // the cube of half-size max(radius, height/2)).
    const double r = c.outer_radius_m * kMmPerM;
    const double h = 0.5 * c.height_m * kMmPerM;
    const double e = std::max(r, h);
    const Eigen::Vector3d centre = c.centre_m * kMmPerM;
    const bool vertical = std::abs(c.axis.z()) > 0.999;
    const Eigen::Vector3d half = vertical ? Eigen::Vector3d(r, r, h) : Eigen::Vector3d::Constant(e);
    grow(centre - half);
    grow(centre + half);
  }
  const double wr = rig.workspace.xy_radius_m * kMmPerM;
  grow(Eigen::Vector3d(-wr, -wr, rig.workspace.z_min_m * kMmPerM));
  grow(Eigen::Vector3d(wr, wr, rig.workspace.z_max_m * kMmPerM));
  if (lo.x() > hi.x()) {  // empty rig
    lo = Eigen::Vector3d::Constant(-100.0);
    hi = Eigen::Vector3d::Constant(100.0);
  }
  SceneBounds b;
  b.min_mm = lo - Eigen::Vector3d::Constant(margin_mm);
  b.max_mm = hi + Eigen::Vector3d::Constant(margin_mm);
  return b;
}

std::array<Panel, 3> LayoutPanels(int width, int height, const SceneBounds& bounds,
                                  const std::array<ViewTransform, 3>& transforms,
                                  const LayoutOptions& options) {
  const double slot_w = static_cast<double>(width) / 3.0;
  const double panel_w = std::max(1.0, slot_w - options.left_px - options.right_px);
  const double panel_h =
      std::max(1.0, static_cast<double>(height) - options.top_px - options.bottom_px);
  const Eigen::Vector3d extent = bounds.max_mm - bounds.min_mm;
  const Eigen::Vector3d mid = 0.5 * (bounds.max_mm + bounds.min_mm);
  double scale = 1e300;
  const View views[3] = {View::kXY, View::kXZ, View::kYZ};
  for (View v : views) {
    const Eigen::Vector2d e = ToPlane(v, extent);
    scale = std::min(scale, std::min(panel_w / std::max(e.x(), 1e-9),
                                     panel_h / std::max(e.y(), 1e-9)));
  }
  std::array<Panel, 3> panels;
  for (int i = 0; i < 3; ++i) {
    Panel& p = panels[static_cast<std::size_t>(i)];
    const ViewTransform& t = transforms[static_cast<std::size_t>(i)];
    p.view = views[i];
    p.rect = {slot_w * i + options.left_px, options.top_px, panel_w, panel_h};
    p.px_per_mm = scale * std::max(t.zoom, 1e-6);
    p.centre_mm = ToPlane(p.view, mid) + t.pan_mm;
  }
  return panels;
}

double NiceTickStep_mm(double px_per_mm, double min_px) {
  const double raw = min_px / std::max(px_per_mm, 1e-12);
  const double decade = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * decade >= raw * (1.0 - 1e-12)) return m * decade;
  }
  return 10.0 * decade;
}

std::vector<double> TickValues(double lo, double hi, double step, int max_ticks) {
  std::vector<double> out;
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(step > 0.0) || !std::isfinite(step)) {
    return out;
  }
  const double first = std::ceil(lo / step);
  const double last = std::floor((hi + 1e-9) / step);
  if (!std::isfinite(first) || !std::isfinite(last) || last < first ||
      last - first >= static_cast<double>(max_ticks)) {
    return out;
  }
  for (double k = first; k <= last; k += 1.0) {
    const double v = k * step;
    if (!out.empty() && !(v > out.back())) break;  // k beyond 2^53: no longer advancing
    out.push_back(v);
  }
  return out;
}

Rgba CoilColour(double current_A, double limit_A) {
  constexpr Rgba kGrey{0.80f, 0.80f, 0.80f, 1.0f};
  constexpr Rgba kRed{0.86f, 0.08f, 0.06f, 1.0f};
  constexpr Rgba kBlue{0.06f, 0.22f, 0.90f, 1.0f};
  if (!std::isfinite(current_A)) return kGrey;
  const double limit = limit_A > 0.0 ? limit_A : 1.0;
  const double u = std::min(1.0, std::abs(current_A) / limit);
  if (!(u > 1e-4)) return kGrey;
  // Any non-zero current is visibly tinted (0.3); full boldness at the current limit.
  const float t = static_cast<float>(0.3 + 0.7 * std::sqrt(u));
  const Rgba& c = current_A > 0.0 ? kRed : kBlue;
  return {kGrey.r + (c.r - kGrey.r) * t, kGrey.g + (c.g - kGrey.g) * t,
          kGrey.b + (c.b - kGrey.b) * t, 1.0f};
}

Rgba LocalizerColour(const std::string& name) {
  std::string n;
  for (char ch : name) n += static_cast<char>(ch == '-' ? '_' : std::toupper(static_cast<unsigned char>(ch)));
  if (n == "OPTOTRAK") return {0.10f, 0.65f, 0.20f, 1.0f};           // green
  if (n == "DIPOLE") return {1.00f, 0.55f, 0.00f, 1.0f};             // orange
  if (n == "MAGLEV") return {0.75f, 0.10f, 0.75f, 1.0f};             // magenta
  if (n == "GIVEN_ORIENTATION") return {0.00f, 0.70f, 0.80f, 1.0f};  // teal
  if (n == "TRUTH") return {0.10f, 0.10f, 0.10f, 1.0f};              // black
  const std::size_t h = std::hash<std::string>{}(n);
  const float hue = static_cast<float>(h % 360) / 60.0f;
  const float x = 1.0f - std::abs(std::fmod(hue, 2.0f) - 1.0f);
  const int sector = static_cast<int>(hue);
  const float r[6] = {1, x, 0, 0, x, 1}, g[6] = {x, 1, 1, x, 0, 0}, b[6] = {0, 0, x, 1, 1, x};
  return {0.8f * r[sector % 6], 0.8f * g[sector % 6], 0.8f * b[sector % 6], 1.0f};
}

FieldLine FieldLineLength(double magnitude_gauss, double gain_mm_per_gauss, double min_mm,
                          double max_mm, double direction_only_mm) {
  FieldLine f;
  const double l = gain_mm_per_gauss * magnitude_gauss;
  if (!(l >= min_mm)) {  // also NaN
    f.length_mm = magnitude_gauss > 0.0 ? direction_only_mm : 0.0;
    f.shows_magnitude = false;
  } else {
    f.length_mm = std::min(l, max_mm);
    f.shows_magnitude = true;
  }
  return f;
}

}  // namespace magloc::viewer
