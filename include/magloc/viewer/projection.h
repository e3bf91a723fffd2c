// Pure projection maths of the viewer (section 3.8.2, Figure 3-14): three orthographic views of
// the board frame, side by side, all at the same scale, each with its own zoom and pan.
//
//   XY (top):   horizontal x, vertical y, seen from +z.
//   XZ (front): horizontal x, vertical z, seen from -y.
//   YZ (side):  horizontal y, vertical z, seen from +x.
//
// World coordinates here are millimetres (the viewer is an I/O edge); pixels have their origin at
// the top-left of the image with y growing downwards. No OpenGL in this header: it is unit-tested
// on its own.
#pragma once

#include <array>
#include <vector>
#include <string>

#include <Eigen/Core>

#include "magloc/core/rig.h"

namespace magloc::viewer {

enum class View { kXY = 0, kXZ = 1, kYZ = 2 };

/// "XY (top)", "XZ (front)", "YZ (side)".
const char* ViewTitle(View view);
/// Names of the horizontal and vertical world axes: "x"/"y", "x"/"z", "y"/"z".
const char* HorizontalAxisName(View view);
const char* VerticalAxisName(View view);

/// (horizontal, vertical) world coordinates of a 3-D point p in view `view` (same unit as p).
Eigen::Vector2d ToPlane(View view, const Eigen::Vector3d& p);
/// Depth of p towards the viewer: larger is nearer (z for XY, -y for XZ, x for YZ). Used to
/// paint far things first.
double Depth(View view, const Eigen::Vector3d& p);

/// An axis-aligned rectangle in pixels (top-left origin, y down).
struct PixelRect {
  double x = 0.0;
  double y = 0.0;
  double width = 0.0;
  double height = 0.0;
  bool Contains(const Eigen::Vector2d& px) const {
    return px.x() >= x && px.x() <= x + width && px.y() >= y && px.y() <= y + height;
  }
};

/// Zoom and pan of one view, set by the user. zoom multiplies the common scale; pan_mm moves the
/// world point shown at the panel centre (horizontal, vertical).
struct ViewTransform {
  double zoom = 1.0;
  Eigen::Vector2d pan_mm = Eigen::Vector2d::Zero();
};

/// One projection panel: maps board-frame millimetres to pixels.
///   px = rect.x + rect.width/2  + (h - centre_mm.h) * px_per_mm
///   py = rect.y + rect.height/2 - (v - centre_mm.v) * px_per_mm
struct Panel {
  View view = View::kXY;
  PixelRect rect;
  Eigen::Vector2d centre_mm = Eigen::Vector2d::Zero();
  double px_per_mm = 1.0;

  Eigen::Vector2d ToPixel(const Eigen::Vector3d& p_mm) const;
  /// Pixel offset of a world displacement d_mm (a direction times a length).
  Eigen::Vector2d ToPixelOffset(const Eigen::Vector3d& d_mm) const;
  /// World (horizontal, vertical) mm under pixel px.
  Eigen::Vector2d ToPlaneMm(const Eigen::Vector2d& px) const;
};

/// The region of the board frame that the views should show (mm).
struct SceneBounds {
  Eigen::Vector3d min_mm = Eigen::Vector3d::Constant(-100.0);
  Eigen::Vector3d max_mm = Eigen::Vector3d::Constant(100.0);
};

/// Bounds covering the rig's sensors, coils (their outer radius and height) and workspace, plus
/// `margin_mm` on every side.
SceneBounds BoundsOfRig(const Rig& rig, double margin_mm = 8.0);

/// Placement of the three panels in an image.
struct LayoutOptions {
  double top_px = 150.0;     ///< Reserved at the top for the statistics and legend.
  double bottom_px = 44.0;   ///< Reserved below the panels for the tick labels and axis names.
  double left_px = 56.0;     ///< Left of each panel, for the vertical tick labels.
  double right_px = 14.0;    ///< Right of each panel.
};

/// Lays out XY, XZ, YZ left to right in a width x height image. All three share one scale
/// (px per mm) — the largest at which every panel shows its bounds entirely at zoom 1 — then
/// each view's zoom multiplies it and its pan shifts its centre. At zoom 1 and no pan each panel
/// shows the centre of its bounds at its own centre, so XZ and YZ put a given z on the same row.
std::array<Panel, 3> LayoutPanels(int width, int height, const SceneBounds& bounds,
                                  const std::array<ViewTransform, 3>& transforms,
                                  const LayoutOptions& options = LayoutOptions());

/// A "nice" tick spacing in mm (1, 2 or 5 times a power of ten) such that ticks are at least
/// `min_px` pixels apart at `px_per_mm`.
double NiceTickStep_mm(double px_per_mm, double min_px);

/// The multiples of `step` in [lo, hi] (at most `max_ticks` of them; none when the inputs are
/// not finite or a step would not advance the value, e.g. at 1e308 mm).
std::vector<double> TickValues(double lo, double hi, double step, int max_ticks = 200);

/// RGBA colour, components in [0, 1].
struct Rgba {
  float r = 0.0f;
  float g = 0.0f;
  float b = 0.0f;
  float a = 1.0f;
};

/// Colour of a coil square for `current_A` out of `limit_A`: faded grey at zero, towards a bold
/// red for positive and a bold blue for negative currents, bolder with |current| / limit.
Rgba CoilColour(double current_A, double limit_A);

/// Colour of a localizer's estimate by channel suffix / source name (DIPOLE, MAGLEV,
/// GIVEN_ORIENTATION, OPTOTRAK, TRUTH; anything else gets a stable colour from its name).
Rgba LocalizerColour(const std::string& name);

/// Length on screen (mm in the board frame) of a sensor's field line, and whether it shows the
/// magnitude: length = gain_mm_per_gauss * |B|, capped at max_mm; when that is shorter than
/// min_mm the line only shows the direction and has length direction_only_mm.
struct FieldLine {
  double length_mm = 0.0;
  bool shows_magnitude = false;
};
FieldLine FieldLineLength(double magnitude_gauss, double gain_mm_per_gauss, double min_mm,
                          double max_mm, double direction_only_mm);

}  // namespace magloc::viewer
