// The shipped coil table against the exact evaluator; continuity; parsing; reproducibility.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"

namespace magloc::physics {
namespace {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Errors {
  double field = 0;     // max |dB| / |B|
  double gradient = 0;  // max |dG| / |G|
  int n = 0;
};

void Accumulate(const CoilArrayField& table, const CoilArrayField& exact, int coil,
                const Eigen::Vector3d& at, Errors* e) {
  Eigen::Matrix3d Gt, Ge;
  const Eigen::Vector3d bt = table.FieldPerAmpWithGradient(coil, at, &Gt);
  const Eigen::Vector3d be = exact.FieldPerAmpWithGradient(coil, at, &Ge);
  e->field = std::max(e->field, (bt - be).norm() / be.norm());
  e->gradient = std::max(e->gradient, (Gt - Ge).norm() / Ge.norm());
  ++e->n;
}

TEST(CoilTable, ShippedTableIsUsedAndMatchesDefaultCoil) {
  const Rig rig = LoadRig(DefaultRigPath());
  const auto table = CoilFieldTable::Load(CoilFieldTable::DefaultPath());
  EXPECT_TRUE(table->geometry().SameAs(CoilGeometry::From(rig.coils[0])));
  const CoilArrayField a = MakeCoilArray(rig, CoilModelKind::kTable);
  EXPECT_EQ(&a.model(), table.get()) << a.model().Describe();
  // Cached: a second array shares the same model object.
  const CoilArrayField b = MakeCoilArray(rig, CoilModelKind::kTable);
  EXPECT_EQ(&a.model(), &b.model());
  const CoilArrayField c = MakeCoilArray(rig, CoilModelKind::kExact);
  const CoilArrayField d = MakeCoilArray(rig, CoilModelKind::kExact);
  EXPECT_EQ(&c.model(), &d.model());
  EXPECT_NE(&a.model(), &c.model());
}

TEST(CoilTable, TableVsExactAtSensorsAndWorkspace) {
  for (const std::string rig_name : {"default_rig.yaml", "rig_64_sensors.yaml"}) {
    const Rig rig = LoadRig(ModelsDir() + "/" + rig_name);
    const CoilArrayField table = MakeCoilArray(rig, CoilModelKind::kTable);
    const CoilArrayField exact = MakeCoilArray(rig, CoilModelKind::kExact);
    Errors sensors, workspace;
    for (const SensorSite& s : rig.sensors) {
      for (int i = 0; i < rig.num_coils(); ++i) Accumulate(table, exact, i, s.position_m, &sensors);
    }
    std::mt19937_64 rng(17);
    std::uniform_real_distribution<double> U(-1, 1), Z(rig.workspace.z_min_m, rig.workspace.z_max_m);
    for (int t = 0; t < 60; ++t) {
      Eigen::Vector3d p(U(rng), U(rng), 0);
      if (p.squaredNorm() > 1) continue;
      p *= rig.workspace.xy_radius_m;
      p.z() = Z(rng);
      for (int i = 0; i < rig.num_coils(); ++i) Accumulate(table, exact, i, p, &workspace);
    }
    std::printf("[ table vs exact, %s ] sensors (%d pairs): field %.2e, gradient %.2e; "
                "workspace (%d pairs): field %.2e, gradient %.2e\n",
                rig_name.c_str(), sensors.n, sensors.field, sensors.gradient, workspace.n,
                workspace.field, workspace.gradient);
    EXPECT_LT(sensors.field, 1e-4);
    EXPECT_LT(sensors.gradient, 1e-3);
    EXPECT_LT(workspace.field, 1e-4);
    EXPECT_LT(workspace.gradient, 1e-3);
  }
}

TEST(CoilTable, TableVsExactOverTheGrid) {
  // Everywhere in the grid at least 2 mm from the winding, relative to the local |B|.
  const auto table = CoilFieldTable::Load(CoilFieldTable::DefaultPath());
  const ThickCoilExact exact(table->geometry());
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> R(0, table->grid().r_max_m),
      Z(-table->grid().z_max_m, table->grid().z_max_m);
  double worst = 0, worst_near = 0;
  for (int t = 0; t < 4000; ++t) {
    const double r = R(rng), z = Z(rng);
    const double d = table->geometry().DistanceToWinding(r, z);
    if (d < 2e-3) continue;
    const FieldRZ a = table->FieldPerAmp(r, z), b = exact.FieldPerAmp(r, z);
    const double err = std::hypot(a.b_r - b.b_r, a.b_z - b.b_z) / std::hypot(b.b_r, b.b_z);
    worst = std::max(worst, err);
    if (d < 10e-3) worst_near = std::max(worst_near, err);
  }
  std::printf("[ table vs exact over the grid ] max rel field error %.2e (2..10 mm from the "
              "winding: %.2e)\n", worst, worst_near);
  EXPECT_LT(worst, 1e-3);
}

TEST(CoilTable, ValueAndGradientContinuousAcrossCells) {
  const auto table = CoilFieldTable::Load(CoilFieldTable::DefaultPath());
  const double h = table->grid().step_m, e = 1e-10;
  for (const auto& rz : std::vector<std::pair<double, double>>{
           {20 * h, 0.0305}, {3 * h, 0.04}, {40 * h, -0.0285}, {100 * h, 0.07}}) {
    // Across an r edge and a z edge (and z = 0, the mirror plane).
    for (const auto& d : std::vector<std::pair<double, double>>{{e, 0}, {0, e}}) {
      Eigen::Matrix2d J1, J2;
      const double r = d.first > 0 ? rz.first : rz.first + 0.3 * h;
      const double z = d.second > 0 ? std::round(rz.second / h) * h : rz.second;
      const FieldRZ a = table->FieldPerAmpWithGradient(r - d.first, z - d.second, &J1);
      const FieldRZ b = table->FieldPerAmpWithGradient(r + d.first, z + d.second, &J2);
      const double scale = std::hypot(a.b_r, a.b_z);
      EXPECT_LT(std::hypot(a.b_r - b.b_r, a.b_z - b.b_z) / scale, 1e-7);
      EXPECT_LT((J1 - J2).norm() / J1.norm(), 1e-6);
    }
  }
  Eigen::Matrix2d J1, J2;
  table->FieldPerAmpWithGradient(0.03, 1e-9, &J1);
  table->FieldPerAmpWithGradient(0.03, -1e-9, &J2);
  EXPECT_LT((J1 - J2).norm() / J1.norm(), 1e-6);
}

TEST(CoilTable, MirrorSymmetryAndOutsideGrid) {
  const auto table = CoilFieldTable::Load(CoilFieldTable::DefaultPath());
  const FieldRZ p = table->FieldPerAmp(0.0234, 0.0412), m = table->FieldPerAmp(0.0234, -0.0412);
  EXPECT_EQ(p.b_r, -m.b_r);
  EXPECT_EQ(p.b_z, m.b_z);
  // Outside the grid the exact evaluator answers.
  const ThickCoilExact exact(table->geometry());
  for (const auto& rz : std::vector<std::pair<double, double>>{{0.3, 0.01}, {0.01, -0.4}}) {
    EXPECT_FALSE(table->InGrid(rz.first, rz.second));
    const FieldRZ a = table->FieldPerAmp(rz.first, rz.second), b = exact.FieldPerAmp(rz.first, rz.second);
    EXPECT_DOUBLE_EQ(a.b_r, b.b_r);
    EXPECT_DOUBLE_EQ(a.b_z, b.b_z);
  }
}

TEST(CoilTable, ShippedFileIsReproducible) {
  const auto table = CoilFieldTable::Load(CoilFieldTable::DefaultPath());
  CoilTableGrid grid = table->grid();
  const std::string text = GenerateCoilTableText(table->geometry(), grid);
  EXPECT_TRUE(text == ReadFile(CoilFieldTable::DefaultPath()))
      << "models/coil_table.txt differs from what the generator writes: regenerate it";
}

TEST(CoilTable, MalformedTablesGiveClearErrors) {
  CoilTableGrid small;
  small.r_max_m = 0.004;
  small.z_max_m = 0.003;
  const std::string good = GenerateCoilTableText(CoilGeometry{}, small);
  EXPECT_NO_THROW(CoilFieldTable::Parse(good, "good"));
  auto expect_error = [](const std::string& text, const std::string& what) {
    try {
      CoilFieldTable::Parse(text, "t.txt");
      ADD_FAILURE() << "no error for: " << what;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("t.txt: "), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect_error("hello\n", "missing 'format");
  expect_error(good.substr(0, good.size() - 40), "ran out");
  std::string bad = good;
  bad.replace(bad.find("nr=5"), 4, "nr=x");
  expect_error(bad, "nr");
  expect_error(good + "1 2 3\n", "more values");
  std::string nan = good;
  nan.replace(nan.rfind('\n', nan.size() - 2) + 1, 15, "nan            ");
  expect_error(nan, "non-finite");
  EXPECT_THROW(CoilFieldTable::Load("/nonexistent/coil_table.txt"), std::runtime_error);
}

}  // namespace
}  // namespace magloc::physics
