// libFuzzer target: the empirical coil-model loader (LoadCoilModel, src/calib/coil_test.cpp).
// Any file gives a gain matrix or an error naming the file; an accepted model is finite.
#include <cstdint>
#include <string>

#include "fuzz_file.h"
#include "loader_contract.h"
#include "magloc/calib/coil_test.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = magloc::fuzz::TempInputPath("_coil.yaml");
  if (!magloc::fuzz::WriteInput(path, data, size)) return 0;
  magloc::fuzz::ExpectLoadOrCleanError("coil_model_fuzzer", path, [&] {
    Eigen::VectorXd baseline_T;
    const Eigen::MatrixXd G = magloc::calib::LoadCoilModel(path, &baseline_T);
    if (!G.allFinite() || !baseline_T.allFinite()) {
      magloc::fuzz::Finding("coil_model_fuzzer", "non-finite coil model accepted");
    }
  });
  return 0;
}
