// The control module's names for the one coil-perturbation model (core/coil_model_error.h).
#pragma once

#include "magloc/core/coil_model_error.h"

namespace magloc::control {

using magloc::CoilModelError;
using magloc::ParseCoilModelError;
using magloc::PerturbCoils;

}  // namespace magloc::control
