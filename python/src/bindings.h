// The parts of the _magloc extension module, one per C++ module they expose.
#pragma once

#include <memory>
#include <string>

#include <pybind11/pybind11.h>

#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"

namespace magloc::python {

namespace py = pybind11;

void BindRig(py::module_& m);
void BindField(py::module_& field);
void BindLocalizer(py::module_& m);
void BindSimulate(py::module_& simulate);
void BindRecording(py::module_& m);
void BindSim(py::module_& sim);

/// "table" | "exact" -> the coil model kind; ValueError otherwise.
physics::CoilModelKind CoilModelByName(const std::string& model);
/// The rig's coil array with the shipped table (exact evaluator when the table is unusable).
physics::CoilArrayField RuntimeCoilArray(const Rig& rig);

}  // namespace magloc::python
