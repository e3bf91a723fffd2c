// Pure projection maths and colour rules of the viewer, checked against hand-computed values.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "magloc/core/rig.h"
#include "magloc/viewer/projection.h"

namespace magloc::viewer {
namespace {

TEST(ViewerProjection, ToPlanePicksTheViewAxes) {
  const Eigen::Vector3d p(1.0, 2.0, 3.0);
  EXPECT_EQ(ToPlane(View::kXY, p), Eigen::Vector2d(1.0, 2.0));
  EXPECT_EQ(ToPlane(View::kXZ, p), Eigen::Vector2d(1.0, 3.0));
  EXPECT_EQ(ToPlane(View::kYZ, p), Eigen::Vector2d(2.0, 3.0));
}

TEST(ViewerProjection, DepthIsTowardsTheViewer) {
  // Top view from +z, front view from -y, side view from +x.
  EXPECT_GT(Depth(View::kXY, {0, 0, 10}), Depth(View::kXY, {0, 0, 0}));
  EXPECT_GT(Depth(View::kXZ, {0, -10, 0}), Depth(View::kXZ, {0, 10, 0}));
  EXPECT_GT(Depth(View::kYZ, {10, 0, 0}), Depth(View::kYZ, {-10, 0, 0}));
}

TEST(ViewerProjection, PanelMapsMillimetresToPixelsWithYDown) {
  Panel p;
  p.view = View::kXY;
  p.rect = {100.0, 50.0, 400.0, 300.0};
  p.centre_mm = {10.0, 20.0};
  p.px_per_mm = 2.0;
  // px = 100 + 200 + (30 - 10) * 2 = 340; py = 50 + 150 - (-7 - 20) * 2 = 254.
  const Eigen::Vector2d px = p.ToPixel({30.0, -7.0, 5.0});
  EXPECT_DOUBLE_EQ(px.x(), 340.0);
  EXPECT_DOUBLE_EQ(px.y(), 254.0);
  // The panel centre shows centre_mm.
  EXPECT_EQ(p.ToPixel({10.0, 20.0, -99.0}), Eigen::Vector2d(300.0, 200.0));
  // Up in the world is up on screen (smaller pixel y).
  EXPECT_LT(p.ToPixel({10.0, 21.0, 0.0}).y(), 200.0);
  // Inverse.
  const Eigen::Vector2d w = p.ToPlaneMm(px);
  EXPECT_NEAR(w.x(), 30.0, 1e-12);
  EXPECT_NEAR(w.y(), -7.0, 1e-12);
  // Offsets scale without the translation.
  EXPECT_EQ(p.ToPixelOffset({1.0, 1.0, 0.0}), Eigen::Vector2d(2.0, -2.0));

  p.view = View::kYZ;  // horizontal y, vertical z
  EXPECT_EQ(p.ToPixel({-50.0, 10.0, 20.0}), Eigen::Vector2d(300.0, 200.0));
}

TEST(ViewerProjection, LayoutSharesOneScaleAndFitsTheBindingPanel) {
  SceneBounds b;
  b.min_mm = {-100.0, -50.0, 0.0};
  b.max_mm = {100.0, 50.0, 100.0};
  LayoutOptions o;
  o.top_px = 100.0;
  o.bottom_px = 50.0;
  o.left_px = 50.0;
  o.right_px = 10.0;
  const std::array<ViewTransform, 3> t{};
  const auto panels = LayoutPanels(1200, 500, b, t, o);
  // Slots of 400 px: plot areas 340 x 350 at x = 50, 450, 850. XY and XZ span 200 mm
  // horizontally: 340 / 200 = 1.7 px/mm binds (YZ alone would allow 3.4).
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(panels[i].px_per_mm, 1.7);
    EXPECT_DOUBLE_EQ(panels[i].rect.x, 50.0 + 400.0 * i);
    EXPECT_DOUBLE_EQ(panels[i].rect.y, 100.0);
    EXPECT_DOUBLE_EQ(panels[i].rect.width, 340.0);
    EXPECT_DOUBLE_EQ(panels[i].rect.height, 350.0);
  }
  EXPECT_EQ(panels[0].view, View::kXY);
  EXPECT_EQ(panels[1].view, View::kXZ);
  EXPECT_EQ(panels[2].view, View::kYZ);
  // The bounds' x ends touch the XZ panel's edges; z = 50 is at its vertical centre.
  EXPECT_NEAR(panels[1].ToPixel({100.0, 0.0, 50.0}).x(), 450.0 + 340.0, 1e-9);
  EXPECT_NEAR(panels[1].ToPixel({-100.0, 0.0, 50.0}).x(), 450.0, 1e-9);
  EXPECT_NEAR(panels[1].ToPixel({0.0, 0.0, 50.0}).y(), 100.0 + 175.0, 1e-9);
  // XZ and YZ put the same z on the same row.
  EXPECT_DOUBLE_EQ(panels[1].ToPixel({0, 0, 80}).y(), panels[2].ToPixel({0, 0, 80}).y());
}

TEST(ViewerProjection, ZoomAndPanArePerView) {
  SceneBounds b;
  b.min_mm = {-100.0, -100.0, -100.0};
  b.max_mm = {100.0, 100.0, 100.0};
  std::array<ViewTransform, 3> t{};
  const auto base = LayoutPanels(900, 400, b, t, LayoutOptions());
  t[1].zoom = 2.0;
  t[2].pan_mm = {10.0, -5.0};
  const auto moved = LayoutPanels(900, 400, b, t, LayoutOptions());
  EXPECT_DOUBLE_EQ(moved[0].px_per_mm, base[0].px_per_mm);
  EXPECT_DOUBLE_EQ(moved[1].px_per_mm, 2.0 * base[1].px_per_mm);
  EXPECT_DOUBLE_EQ(moved[2].px_per_mm, base[2].px_per_mm);
  // Panning the side view by (10, -5) mm shows world (10, -5) at its centre.
  const Eigen::Vector2d centre(moved[2].rect.x + 0.5 * moved[2].rect.width,
                               moved[2].rect.y + 0.5 * moved[2].rect.height);
  EXPECT_NEAR((moved[2].ToPixel({0.0, 10.0, -5.0}) - centre).norm(), 0.0, 1e-9);
}

TEST(ViewerProjection, NiceTickSteps) {
  EXPECT_DOUBLE_EQ(NiceTickStep_mm(2.0, 42.0), 50.0);   // >= 21 mm -> 50
  EXPECT_DOUBLE_EQ(NiceTickStep_mm(2.0, 40.0), 20.0);   // exactly 20 mm
  EXPECT_DOUBLE_EQ(NiceTickStep_mm(1.0, 100.0), 100.0);
  EXPECT_DOUBLE_EQ(NiceTickStep_mm(30.0, 42.0), 2.0);   // 1.4 mm -> 2
  EXPECT_NEAR(NiceTickStep_mm(300.0, 42.0), 0.2, 1e-12);
}

TEST(ViewerProjection, TickValuesAdvanceOrStop) {
  const std::vector<double> t = TickValues(-12.0, 31.0, 10.0);
  ASSERT_EQ(t.size(), 5u);
  EXPECT_DOUBLE_EQ(t.front(), -10.0);
  EXPECT_DOUBLE_EQ(t.back(), 30.0);
  // At 1e308 mm a step of 50 mm no longer changes the value: no ticks, no endless loop.
  EXPECT_TRUE(TickValues(1e308, 1.7e308, 50.0).empty());
  EXPECT_LE(TickValues(1e300, 1e300 + 1e290, 1e288).size(), 200u);
  EXPECT_TRUE(TickValues(0.0, std::nan(""), 1.0).empty());
  EXPECT_TRUE(TickValues(0.0, 1.0, 0.0).empty());
  EXPECT_TRUE(TickValues(-std::numeric_limits<double>::infinity(), 1.0, 1.0).empty());
  // Far from the origin, where k * step repeats: each value is strictly larger than the last.
  const std::vector<double> far = TickValues(9.007199254740992e15, 9.007199254740992e15 + 8.0, 1.0);
  for (std::size_t i = 1; i < far.size(); ++i) EXPECT_GT(far[i], far[i - 1]);
}

TEST(ViewerProjection, BoundsOfTheDefaultRigCoverCoilsSensorsAndWorkspace) {
  const Rig rig = LoadRig(DefaultRigPath());
  const SceneBounds b = BoundsOfRig(rig, 0.0);
  // Outermost coils: centres x = +-87.5 mm, outer radius 12.5 mm.
  EXPECT_NEAR(b.max_mm.x(), 100.0, 1e-6);
  EXPECT_NEAR(b.min_mm.x(), -100.0, 1e-6);
  EXPECT_LE(b.min_mm.z(), 0.0);  // sensors at z = 0 (and coil bottoms at 15 mm)
  EXPECT_NEAR(b.max_mm.z(), rig.workspace.z_max_m * 1e3, 1e-6);
}

bool IsGrey(const Rgba& c) { return c.r == c.g && c.g == c.b; }

TEST(ViewerColours, CoilColourFollowsTheCurrent) {
  const Rgba zero = CoilColour(0.0, 4.0);
  EXPECT_TRUE(IsGrey(zero));
  EXPECT_TRUE(IsGrey(CoilColour(std::nan(""), 4.0)));
  const Rgba plus = CoilColour(4.0, 4.0);
  const Rgba minus = CoilColour(-4.0, 4.0);
  EXPECT_GT(plus.r, plus.g + 0.5f);
  EXPECT_GT(plus.r, plus.b + 0.5f);
  EXPECT_GT(minus.b, minus.r + 0.5f);
  EXPECT_GT(minus.b, minus.g + 0.4f);
  // Bolder with magnitude; clamped beyond the limit; small currents still tinted.
  const Rgba weak = CoilColour(0.5, 4.0);
  EXPECT_GT(plus.r - plus.g, weak.r - weak.g);
  EXPECT_GT(weak.r - weak.g, 0.2f);
  const Rgba over = CoilColour(9.0, 4.0);
  EXPECT_FLOAT_EQ(over.g, plus.g);
}

TEST(ViewerColours, LocalizerColoursAreDistinctAndNameTolerant) {
  const char* names[] = {"OPTOTRAK", "DIPOLE", "MAGLEV", "GIVEN_ORIENTATION", "TRUTH"};
  for (int i = 0; i < 5; ++i) {
    for (int j = i + 1; j < 5; ++j) {
      const Rgba a = LocalizerColour(names[i]), b = LocalizerColour(names[j]);
      EXPECT_GT(std::abs(a.r - b.r) + std::abs(a.g - b.g) + std::abs(a.b - b.b), 0.3f)
          << names[i] << " vs " << names[j];
    }
  }
  const Rgba a = LocalizerColour("given-orientation"), b = LocalizerColour("GIVEN_ORIENTATION");
  EXPECT_EQ(a.r, b.r);
  EXPECT_EQ(a.g, b.g);
  const Rgba c = LocalizerColour("SOMETHING_NEW"), d = LocalizerColour("SOMETHING_NEW");
  EXPECT_EQ(c.r, d.r);  // stable
}

TEST(ViewerColours, FieldLineLengthByMagnitudeOrDirectionOnly) {
  // gain 2 mm/G, min 3 mm, max 20 mm, direction-only 7 mm.
  FieldLine f = FieldLineLength(5.0, 2.0, 3.0, 20.0, 7.0);
  EXPECT_TRUE(f.shows_magnitude);
  EXPECT_DOUBLE_EQ(f.length_mm, 10.0);
  f = FieldLineLength(50.0, 2.0, 3.0, 20.0, 7.0);
  EXPECT_TRUE(f.shows_magnitude);
  EXPECT_DOUBLE_EQ(f.length_mm, 20.0);
  f = FieldLineLength(1.0, 2.0, 3.0, 20.0, 7.0);  // 2 mm < 3 mm: direction only
  EXPECT_FALSE(f.shows_magnitude);
  EXPECT_DOUBLE_EQ(f.length_mm, 7.0);
  f = FieldLineLength(0.0, 2.0, 3.0, 20.0, 7.0);
  EXPECT_DOUBLE_EQ(f.length_mm, 0.0);
  f = FieldLineLength(std::nan(""), 2.0, 3.0, 20.0, 7.0);
  EXPECT_FALSE(f.shows_magnitude);
}

}  // namespace
}  // namespace magloc::viewer
