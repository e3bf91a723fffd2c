// _magloc: the compiled part of the `magloc` Python package (python/magloc re-exports it).
//
// Bindings: pybind11, from Debian's pybind11-dev, not nanobind from PyPI: the in-tree build and
// its ctests then need nothing from the network, and the binding layer's per-call cost does not
// matter here, because every call hands whole (N, ...) arrays to one C++ loop (released GIL).
#include "bindings.h"

PYBIND11_MODULE(_magloc, m) {
  namespace py = pybind11;
  m.doc() = "magloc's C++ core (rig, field models, localizers, simulated array, recordings).";
  magloc::python::BindRig(m);
  py::module_ field = m.def_submodule("field", "Field models: points (N, 3) m -> (N, 3) T.");
  magloc::python::BindField(field);
  magloc::python::BindLocalizer(m);
  py::module_ simulate = m.def_submodule("simulate", "The simulated sensor array and paths.");
  magloc::python::BindSimulate(simulate);
  magloc::python::BindRecording(m);
  py::module_ sim =
      m.def_submodule("sim", "Simulated levitation runs (the library of `magloc sim levitate`).");
  magloc::python::BindSim(sim);
}
