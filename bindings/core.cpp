// Python binding of the control core: parameter table, validation, a
// tick-by-tick Core object and a vectorised replay. Parameter sets cross the
// boundary as a list of doubles in table order (index = wire id).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "legswing/core.hpp"
#include "params_bind.hpp"

namespace py = pybind11;
using namespace legswing;

namespace {

// Build a Params from values in table order WITHOUT validating (so that
// tests can compare validate() on invalid sets too).
Params params_raw(const std::vector<double>& values) {
  if (values.size() != kParamCount) {
    throw std::invalid_argument("expected " + std::to_string(kParamCount) + " parameter values");
  }
  return bind::params_from_doubles(values.data());
}

Params params_checked(const std::vector<double>& values) {
  return bind::validated(params_raw(values));
}

std::vector<double> params_values(const Params& p) {
  std::vector<double> values(kParamCount);
  for (uint16_t id = 0; id < kParamCount; ++id) get_param(p, id, &values[id]);
  return values;
}

py::tuple output_tuple(uint32_t t_us, const Output& o) {
  return py::make_tuple(t_us, o.theta_f, o.omega_f, o.event, o.event_lag, o.z, o.acted,
                        o.adapted, o.pred_error, o.u_cmd, o.u_applied, o.a[0], o.b[0], o.c[0],
                        o.a[1], o.b[1], o.c[1], o.a[2], o.b[2], o.c[2], o.mode, o.errors);
}

class Core {
 public:
  explicit Core(const std::vector<double>& values) : params_(params_checked(values)) {
    core_reset(&state_, params_);
  }
  int start() { return core_start(&state_, params_); }
  void stop() { core_stop(&state_); }
  void estop() { core_estop(&state_); }
  void clear_faults() { core_clear_faults(&state_); }
  int set_param(uint16_t id, double value) { return core_set_param(state_, &params_, id, value); }
  std::vector<double> params() const { return params_values(params_); }
  py::tuple step(uint32_t t_us, double theta, double omega, bool fresh, uint32_t hw_faults) {
    const Input in = {t_us, theta, omega, fresh, hw_faults};
    Output out;
    core_step(params_, &state_, in, &out);
    return output_tuple(t_us, out);
  }

 private:
  Params params_;
  State state_;
};

template <typename T>
py::array_t<T> empty(py::ssize_t n) {
  return py::array_t<T>(n);
}

// Step the core over arrays, continuing from state s; the output columns of
// legswing.sim.reference.replay.OUTPUT_COLUMNS.
py::dict replay_into(const Params& p, State& s, py::array_t<uint32_t, py::array::c_style> t_us,
                     py::array_t<double, py::array::c_style> theta,
                     py::array_t<double, py::array::c_style> omega,
                     py::array_t<uint8_t, py::array::c_style> fresh) {
  const py::ssize_t n = t_us.size();
  if (theta.size() != n || omega.size() != n || fresh.size() != n) {
    throw std::invalid_argument("replay: input arrays differ in length");
  }
  auto col_t = empty<uint32_t>(n);
  auto theta_f = empty<double>(n), omega_f = empty<double>(n), event_lag = empty<double>(n);
  auto z = empty<double>(n), pred = empty<double>(n), u_cmd = empty<double>(n);
  auto u_app = empty<double>(n);
  py::array_t<double> ab[9] = {empty<double>(n), empty<double>(n), empty<double>(n),
                               empty<double>(n), empty<double>(n), empty<double>(n),
                               empty<double>(n), empty<double>(n), empty<double>(n)};
  auto event = empty<int8_t>(n);
  auto acted = empty<uint8_t>(n), adapted = empty<uint8_t>(n), mode = empty<uint8_t>(n);
  auto errors = empty<uint32_t>(n);

  const uint32_t* ti = t_us.data();
  const double* th = theta.data();
  const double* om = omega.data();
  const uint8_t* fr = fresh.data();
  double* abp[9];
  for (int k = 0; k < 9; ++k) abp[k] = ab[k].mutable_data();
  {
    py::gil_scoped_release release;
    uint32_t* ct = col_t.mutable_data();
    double *tf = theta_f.mutable_data(), *of = omega_f.mutable_data(), *el = event_lag.mutable_data();
    double *zz = z.mutable_data(), *pe = pred.mutable_data(), *uc = u_cmd.mutable_data();
    double* ua = u_app.mutable_data();
    int8_t* ev = event.mutable_data();
    uint8_t *ac = acted.mutable_data(), *ad = adapted.mutable_data(), *mo = mode.mutable_data();
    uint32_t* er = errors.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) {
      const Input in = {ti[i], th[i], om[i], fr[i] != 0, 0};
      Output o;
      core_step(p, &s, in, &o);
      ct[i] = ti[i];
      tf[i] = o.theta_f; of[i] = o.omega_f; ev[i] = o.event; el[i] = o.event_lag; zz[i] = o.z;
      ac[i] = o.acted; ad[i] = o.adapted; pe[i] = o.pred_error; uc[i] = o.u_cmd; ua[i] = o.u_applied;
      for (int k = 0; k < 3; ++k) {
        abp[3 * k][i] = o.a[k];
        abp[3 * k + 1][i] = o.b[k];
        abp[3 * k + 2][i] = o.c[k];
      }
      mo[i] = o.mode; er[i] = o.errors;
    }
  }
  py::dict d;
  d["t_us"] = col_t; d["theta_f"] = theta_f; d["omega_f"] = omega_f; d["event"] = event;
  d["event_lag"] = event_lag; d["z"] = z; d["acted"] = acted; d["adapted"] = adapted;
  d["pred_error"] = pred; d["u_cmd"] = u_cmd; d["u_applied"] = u_app;
  const char* names[9] = {"a1", "b1", "c1", "a2", "b2", "c2", "a3", "b3", "c3"};
  for (int k = 0; k < 9; ++k) d[names[k]] = ab[k];
  d["mode"] = mode; d["errors"] = errors;
  return d;
}

py::dict replay(const std::vector<double>& values, py::array_t<uint32_t, py::array::c_style> t_us,
                py::array_t<double, py::array::c_style> theta,
                py::array_t<double, py::array::c_style> omega,
                py::array_t<uint8_t, py::array::c_style> fresh) {
  const Params p = params_checked(values);
  State s;
  core_reset(&s, p);
  core_start(&s, p);
  return replay_into(p, s, t_us, theta, omega, fresh);
}

// replay() over a long stream in chunks: the state carries over, so the
// columns of all chunks equal one replay() of the whole stream.
class Replayer {
 public:
  explicit Replayer(const std::vector<double>& values) : params_(params_checked(values)) {
    core_reset(&state_, params_);
    core_start(&state_, params_);
  }
  py::dict run(py::array_t<uint32_t, py::array::c_style> t_us,
               py::array_t<double, py::array::c_style> theta,
               py::array_t<double, py::array::c_style> omega,
               py::array_t<uint8_t, py::array::c_style> fresh) {
    return replay_into(params_, state_, t_us, theta, omega, fresh);
  }

 private:
  Params params_;
  State state_;
};

// Event-level law over a sequence of (direction, z): for comparing the
// adaptive update alone. Returns one tuple per event. checked = false takes
// the values as they are, unvalidated: the law's own numeric guards then
// are the only ones (tests/test_core_numeric.py).
std::vector<py::tuple> event_sequence(const std::vector<double>& values,
                                      const std::vector<int>& directions,
                                      const std::vector<double>& zs, bool checked) {
  if (directions.size() != zs.size()) throw std::invalid_argument("length mismatch");
  const Params p = checked ? params_checked(values) : params_raw(values);
  AdaptState s;
  adapt_reset(&s, p);
  std::vector<py::tuple> rows;
  rows.reserve(zs.size());
  for (size_t i = 0; i < zs.size(); ++i) {
    const EventResult r = on_event(p, &s, static_cast<int8_t>(directions[i]), zs[i]);
    rows.push_back(py::make_tuple(r.acted, r.adapted, r.pred_error, r.dz, r.u_cmd, r.u_applied,
                                  s.a[0], s.b[0], s.c[0], s.a[1], s.b[1], s.c[1], s.a[2], s.b[2],
                                  s.c[2], r.numeric_fault));
  }
  return rows;
}

}  // namespace

void bind_core(py::module_& m) {
  m.attr("PARAM_COUNT") = static_cast<int>(kParamCount);
  m.def("param_table", [] {
    std::vector<py::tuple> rows;
    for (uint16_t i = 0; i < kParamCount; ++i) {
      const ParamInfo& info = kParamTable[i];
      rows.push_back(py::make_tuple(info.name, info.kind == kKindU8 ? "U8" : "D",
                                    info.default_value, info.unit, info.doc, info.min_value,
                                    info.max_value));
    }
    return rows;
  }, "(name, kind, default, unit, doc, min, max) per parameter, in wire-id order");
  m.def("default_params", [] { return params_values(default_params()); });
  m.def("validate", [](const std::vector<double>& v) { return static_cast<int>(validate(params_raw(v))); });
  m.def("set_param", [](const std::vector<double>& v, uint16_t id, double value) {
    Params p = params_raw(v);
    const int status = set_param(&p, id, value);
    return py::make_tuple(status, params_values(p));
  });
  m.def("replay", &replay, py::arg("params"), py::arg("t_us"), py::arg("theta"), py::arg("omega"),
        py::arg("fresh"));
  m.def("event_sequence", &event_sequence, py::arg("params"), py::arg("directions"),
        py::arg("zs"), py::arg("checked") = true);
  py::class_<Replayer>(m, "Replayer")
      .def(py::init<const std::vector<double>&>())
      .def("run", &Replayer::run, py::arg("t_us"), py::arg("theta"), py::arg("omega"),
           py::arg("fresh"));
  py::class_<Core>(m, "Core")
      .def(py::init<const std::vector<double>&>())
      .def("start", &Core::start)
      .def("stop", &Core::stop)
      .def("estop", &Core::estop)
      .def("clear_faults", &Core::clear_faults)
      .def("set_param", &Core::set_param)
      .def("params", &Core::params)
      .def("step", &Core::step, py::arg("t_us"), py::arg("theta"), py::arg("omega"),
           py::arg("fresh") = true, py::arg("hw_faults") = 0u);
}
