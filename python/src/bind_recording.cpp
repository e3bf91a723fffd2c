// magloc.Recording: an LCM log (magloc record, replay --out, the wizard) read with
// bus::LoadRecording into numpy arrays, one row per sensor frame.
#include <sys/stat.h>

#include <algorithm>
#include <limits>
#include <map>
#include <memory>

#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "magloc/bus/recording.h"
#include "magloc/localize/localizer.h"

namespace magloc::python {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct PyRecording {
  std::string path, source, frame_channel, truth_channel;
  py::dict report;
  py::array_t<std::int64_t> utime, utime_sample, sequence;
  py::array_t<double> frames;
  py::object currents = py::none();
  py::object truth = py::none();
  py::dict poses;
  py::ssize_t size = 0;
};

py::dict ReportDict(const bus::LogReadReport& r) {
  py::dict d;
  d["file_size"] = r.file_size;
  d["bytes_read"] = r.bytes_read;
  d["events_read"] = r.events_read;
  d["events_skipped"] = r.events_skipped;
  d["decode_failures"] = r.decode_failures;
  d["resyncs"] = r.resyncs;
  d["complete"] = r.complete;
  d["description"] = r.Describe();
  return d;
}

py::dict EstimatesDict(const std::vector<localize::PoseEstimate>& es) {
  const py::ssize_t n = static_cast<py::ssize_t>(es.size());
  py::array_t<std::int64_t> ut = NewArrayOf<std::int64_t>({n});
  py::array_t<double> p = NewArray({n, 3}), u = NewArray({n, 3}), cost = NewArray({n});
  py::array_t<std::int32_t> it = NewArrayOf<std::int32_t>({n});
  std::vector<std::string> status(es.size());
  for (py::ssize_t i = 0; i < n; ++i) {
    const localize::PoseEstimate& e = es[static_cast<std::size_t>(i)];
    ut.mutable_data()[i] = e.utime_sample;
    for (int k = 0; k < 3; ++k) {
      p.mutable_data()[3 * i + k] = e.pose.position_m[k];
      u.mutable_data()[3 * i + k] = e.pose.direction[k];
    }
    cost.mutable_data()[i] = e.cost;
    it.mutable_data()[i] = e.iterations;
    status[static_cast<std::size_t>(i)] = localize::ToString(e.status);
  }
  py::dict d;
  d["utime_sample"] = ut;
  d["position"] = p;
  d["direction"] = u;
  d["status"] = StringArray(status);
  d["iterations"] = it;
  d["cost"] = cost;
  return d;
}

std::shared_ptr<PyRecording> Open(const std::string& path) {
  bus::Recording rec;
  std::string error;
  {
    py::gil_scoped_release release;
    try {
      rec = bus::LoadRecording(path);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  if (!error.empty()) Fail(error);
  auto out = std::make_shared<PyRecording>();
  out->path = path;
  out->source = rec.source;
  out->frame_channel = rec.frame_channel;
  out->truth_channel = rec.truth_channel;
  out->report = ReportDict(rec.report);
  const py::ssize_t n = static_cast<py::ssize_t>(rec.samples.size());
  out->size = n;
  int S = 0;
  Eigen::Index C = 0;
  for (const sensors::RecordedSample& s : rec.samples) {
    S = std::max(S, s.frame.num_sensors);
    C = std::max(C, s.currents_A.size());
  }
  out->utime = NewArrayOf<std::int64_t>({n});
  out->utime_sample = NewArrayOf<std::int64_t>({n});
  out->sequence = NewArrayOf<std::int64_t>({n});
  out->frames = NewArray({n, S, 3});
  py::array_t<double> currents = NewArray({n, static_cast<py::ssize_t>(C)});
  py::array_t<double> tp = NewArray({n, 3}), tu = NewArray({n, 3});
  py::array_t<bool> tvalid = NewArrayOf<bool>({n});
  for (py::ssize_t i = 0; i < n; ++i) {
    const sensors::RecordedSample& s = rec.samples[static_cast<std::size_t>(i)];
    out->utime.mutable_data()[i] = s.utime;
    out->utime_sample.mutable_data()[i] = s.frame.utime_sample;
    out->sequence.mutable_data()[i] = s.frame.sequence;
    double* f = out->frames.mutable_data() + 3 * S * i;
    for (int a = 0; a < 3 * S; ++a) {
      f[a] = a < s.frame.num_axes() && s.frame.valid[static_cast<std::size_t>(a)]
                 ? s.frame.field_T[a]
                 : kNaN;
    }
    double* c = currents.mutable_data() + C * i;
    for (Eigen::Index k = 0; k < C; ++k) c[k] = k < s.currents_A.size() ? s.currents_A[k] : kNaN;
    tvalid.mutable_data()[i] = s.has_truth;
    for (int k = 0; k < 3; ++k) {
      tp.mutable_data()[3 * i + k] = s.has_truth ? s.truth.position_m[k] : kNaN;
      tu.mutable_data()[3 * i + k] = s.has_truth ? s.truth.direction[k] : kNaN;
    }
  }
  if (rec.has_currents()) out->currents = currents;
  if (rec.has_truth()) {
    py::dict t;
    t["position"] = tp;
    t["direction"] = tu;
    t["valid"] = tvalid;
    out->truth = t;
  }
  for (const auto& [channel, estimates] : rec.estimates) {
    out->poses[py::str(channel)] = EstimatesDict(estimates);
  }
  return out;
}

}  // namespace

void BindRecording(py::module_& m) {
  py::class_<PyRecording, std::shared_ptr<PyRecording>>(m, "Recording", R"doc(
A recording (LCM log written by `magloc record`, `magloc replay --out`, the wizard), one row
per sensor frame. frames: (N, S, 3) readings in tesla (raw frames when recorded, else
calibrated), NaN where an axis was invalid. utime / utime_sample / sequence: (N,) log time and
sample time (microseconds) and frame counter. currents: (N, C) amperes in force at each frame
(NaN before the first), or None. truth: dict of position (N, 3) m, direction (N, 3), valid (N,)
(the reference pose in force: Optotrak, else Velmex, else the simulation's truth), or None.
poses: {channel: dict of utime_sample, position, direction, status, iterations, cost} for the
estimates recorded live. report: how far the file could be read (a truncated log yields its
valid part).)doc")
      .def_static(
          "open",
          [](const py::object& path_obj) {
            const std::string path =
                py::module_::import("os").attr("fspath")(path_obj).cast<std::string>();
            struct stat st {};
            if (stat(path.c_str(), &st) != 0) {
              PyErr_SetFromErrnoWithFilename(PyExc_OSError, path.c_str());
              throw py::error_already_set();
            }
            return Open(path);
          },
          py::arg("path"), "Reads a whole LCM log. Raises OSError when it cannot be opened.")
      .def_readonly("path", &PyRecording::path)
      .def_readonly("source", &PyRecording::source, "Source of the first frame ('sim ...').")
      .def_readonly("frame_channel", &PyRecording::frame_channel)
      .def_readonly("truth_channel", &PyRecording::truth_channel)
      .def_readonly("report", &PyRecording::report)
      .def_readonly("utime", &PyRecording::utime)
      .def_readonly("utime_sample", &PyRecording::utime_sample)
      .def_readonly("sequence", &PyRecording::sequence)
      .def_readonly("frames", &PyRecording::frames)
      .def_readonly("currents", &PyRecording::currents)
      .def_readonly("truth", &PyRecording::truth)
      .def_readonly("poses", &PyRecording::poses)
      .def("__len__", [](const PyRecording& r) { return r.size; })
      .def("__repr__", [](const PyRecording& r) {
        return "<magloc.Recording '" + r.path + "': " + std::to_string(r.size) + " frames>";
      });
}

}  // namespace magloc::python
