// Python binding of the portable plant (firmware/lib/legswing_plant): the
// deterministic sine, cosine and tanh, one RK4 step of eq. (5) and of the one
// plant, the fit's window simulator, one interval of the event-to-event map
// (the linearisation's box bounds), and the batch runner of the native sweep
// engine, which loops the firmware's own on_event against the RK4
// pendulum over a table of runs with the GIL released.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "legswing/params.hpp"
#include "params_bind.hpp"
#include "legswing/plant/event_loop.hpp"
#include "legswing/plant/pendulum.hpp"
#include "legswing/plant/tick_plant.hpp"
#include "legswing/plant/trig.hpp"

namespace py = pybind11;
using namespace legswing;

namespace {

using F64 = py::array_t<double, py::array::c_style | py::array::forcecast>;
using I32 = py::array_t<int32_t, py::array::c_style | py::array::forcecast>;

// Params in table order, as core.cpp's binding builds them, validated.
Params params_row(const double* values) {
  return bind::validated(bind::params_from_doubles(values));
}

void check_index(const int32_t* idx, py::ssize_t n, py::ssize_t limit, const char* what) {
  for (py::ssize_t i = 0; i < n; ++i) {
    if (idx[i] < 0 || idx[i] >= limit) throw std::invalid_argument(std::string(what) + " out of range");
  }
}

int32_t integrator_of(const std::string& integrator) {
  if (integrator == "taylor") return plant::kIntegratorTaylor;
  if (integrator == "rk4") return plant::kIntegratorRk4;
  throw std::invalid_argument("integrator must be 'taylor' or 'rk4'");
}

// One closed loop per row of the run table:
//   plants[run_plant[i]] = (I, G, c, k), horizon[run_plant[i]],
//   params[run_params[i]] (table order), omega0[i],
//   noise[run_noise[i]] (omega noise per event, rad/s).
// Returns error_pct (runs x periods+1, NaN after a stop), rising, events,
// stopped, steps, pulses, abs_torque (sum of |U| over the pulses).
py::dict run_event_batch(F64 plants, F64 horizon, F64 params, I32 run_plant, I32 run_params,
                         F64 omega0, F64 noise, I32 run_noise, int32_t periods, double step,
                         const std::string& integrator) {
  if (plants.ndim() != 2 || plants.shape(1) != 4) throw std::invalid_argument("plants: shape (P, 4)");
  if (params.ndim() != 2 || params.shape(1) != kParamCount) {
    throw std::invalid_argument("params: shape (Q, " + std::to_string(kParamCount) + ")");
  }
  if (noise.ndim() != 2) throw std::invalid_argument("noise: shape (S, events)");
  if (horizon.size() != plants.shape(0)) throw std::invalid_argument("horizon: one per plant");
  const py::ssize_t n = run_plant.size();
  if (run_params.size() != n || omega0.size() != n || run_noise.size() != n) {
    throw std::invalid_argument("run table columns differ in length");
  }
  if (periods < 1) throw std::invalid_argument("periods must be at least 1");
  if (!(step > 0.0)) throw std::invalid_argument("step must be > 0");
  const int32_t method = integrator_of(integrator);
  check_index(run_plant.data(), n, plants.shape(0), "run_plant");
  check_index(run_params.data(), n, params.shape(0), "run_params");
  check_index(run_noise.data(), n, noise.shape(0), "run_noise");

  const py::ssize_t q = params.shape(0);
  std::vector<Params> sets;
  sets.reserve(static_cast<size_t>(q));
  for (py::ssize_t j = 0; j < q; ++j) sets.push_back(params_row(params.data(j, 0)));
  for (py::ssize_t j = 0; j < plants.shape(0); ++j) {
    if (!(plants.at(j, 0) > 0.0)) throw std::invalid_argument("plant inertia must be > 0");
  }

  const py::ssize_t width = periods + 1;
  py::array_t<double> errors({n, width});
  py::array_t<int32_t> rising(n), events(n);
  py::array_t<bool> stopped(n);
  py::array_t<int64_t> steps(n);
  py::array_t<int32_t> pulses(n);
  py::array_t<double> abs_torque(n);
  {
    const double* pl = plants.data();
    const double* hz = horizon.data();
    const int32_t *rp = run_plant.data(), *rq = run_params.data(), *rn = run_noise.data();
    const double* w0 = omega0.data();
    const double* nz = noise.data();
    const int32_t noise_count = static_cast<int32_t>(noise.shape(1));
    double* err = errors.mutable_data();
    int32_t *ri = rising.mutable_data(), *ev = events.mutable_data();
    bool* st = stopped.mutable_data();
    int64_t* sp = steps.mutable_data();
    int32_t* pu = pulses.mutable_data();
    double* at = abs_torque.mutable_data();
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i) {
      const double* row = pl + 4 * rp[i];
      const plant::Pendulum pend = {row[0], row[1], row[2], row[3]};
      const plant::EventRunConfig config = {method, step, hz[rp[i]], w0[i], periods,
                                            nz + static_cast<py::ssize_t>(rn[i]) * noise_count,
                                            noise_count};
      double* out = err + i * width;
      const plant::EventRunResult r = plant::run_event_loop(pend, sets[rq[i]], config, out);
      for (py::ssize_t k = r.rising; k < width; ++k) out[k] = __builtin_nan("");
      ri[i] = r.rising;
      ev[i] = r.events;
      st[i] = r.stopped;
      sp[i] = r.steps;
      pu[i] = r.pulses;
      at[i] = r.abs_torque;
    }
  }
  py::dict d;
  d["error_pct"] = errors;
  d["rising"] = rising;
  d["events"] = events;
  d["stopped"] = stopped;
  d["steps"] = steps;
  d["pulses"] = pulses;
  d["abs_torque"] = abs_torque;
  return d;
}

// One interval of the event-to-event map (sim/linearize.py's interval_map):
// returns (omega, t) at the closing crossing, or raises if the pendulum
// stopped (no crossing within a horizon).
py::tuple plant_interval(double inertia, double gravity_moment, double damping, double stiffness,
                         double omega0, double torque, double t_s, int32_t crossings, double step,
                         double horizon, const std::string& integrator) {
  const plant::IntervalConfig config = {integrator_of(integrator), step, horizon, omega0,
                                        torque, t_s, crossings};
  const plant::IntervalResult r =
      plant::run_interval({inertia, gravity_moment, damping, stiffness}, config);
  if (!r.valid) {
    throw std::invalid_argument(
        "plant_interval: need inertia > 0, step > 0, finite horizon > 0, finite omega0 != 0, "
        "finite torque, finite t_s >= 0, 1 <= crossings <= 64, at most 1e7 steps per piece");
  }
  if (!r.arrived) throw std::runtime_error("no bottom crossing within the horizon: the pendulum stopped");
  return py::make_tuple(r.omega, r.t);
}

// sim/plant_model.py simulate_windows on the one plant: W windows, each from its
// own state under its own torque (already delayed), one RK4 step of
// dt * stride per stride samples under their mean (zero-order hold).
// params: (7,) for all windows or (W, 7), in plant_model.PARAMETER_NAMES
// order (inertia, gravity_moment, viscous, coulomb, angle_offset,
// torque_delay, stiffness; the delay is the caller's). Returns theta and
// omega at every stride-th sample, (W, N // stride + 1), column 0 the start.
py::tuple plant_simulate_windows(F64 params, F64 theta0, F64 omega0, F64 torque, double dt,
                                 double eps, int32_t stride) {
  if (torque.ndim() != 2) throw std::invalid_argument("torque: shape (W, N)");
  const py::ssize_t w = torque.shape(0), n_all = torque.shape(1);
  const bool per_window = params.ndim() == 2;
  if (!((params.ndim() == 1 && params.shape(0) == 7) ||
        (per_window && params.shape(0) == w && params.shape(1) == 7))) {
    throw std::invalid_argument("params: shape (7,) or (W, 7)");
  }
  if (theta0.size() != w || omega0.size() != w) throw std::invalid_argument("theta0, omega0: shape (W,)");
  if (stride < 1) throw std::invalid_argument("stride must be >= 1");
  if (!(dt > 0.0) || !(eps > 0.0)) throw std::invalid_argument("dt and eps must be > 0");
  const py::ssize_t steps = n_all / stride;
  py::array_t<double> th_out({w, steps + 1}), om_out({w, steps + 1});
  {
    const double* q = params.data();
    const double* t0 = theta0.data();
    const double* w0 = omega0.data();
    const double* u = torque.data();
    double* th = th_out.mutable_data();
    double* om = om_out.mutable_data();
    const double h = dt * static_cast<double>(stride);
    const double inv_stride = 1.0 / static_cast<double>(stride);
    py::gil_scoped_release release;
    for (py::ssize_t j = 0; j < w; ++j) {
      const double* r = q + (per_window ? 7 * j : 0);
      const plant::PlantModel model = {r[0], r[1], r[2], r[3], eps, r[4], 0.0, r[6]};
      plant::PlantState x = {t0[j], w0[j]};
      double* th_row = th + j * (steps + 1);
      double* om_row = om + j * (steps + 1);
      const double* u_row = u + j * n_all;
      th_row[0] = x.theta;
      om_row[0] = x.omega;
      for (py::ssize_t i = 0; i < steps; ++i) {
        double held = u_row[i * stride];
        if (stride > 1) {
          for (int32_t k = 1; k < stride; ++k) held += u_row[i * stride + k];
          held *= inv_stride;
        }
        x = plant::model_rk4_step(model, x, held, h);
        th_row[i + 1] = x.theta;
        om_row[i + 1] = x.omega;
      }
    }
  }
  return py::make_tuple(th_out, om_out);
}

F64 map_unary(F64 x, double (*f)(double)) {
  F64 y(x.request().shape);
  const double* src = x.data();
  double* dst = y.mutable_data();
  for (py::ssize_t i = 0; i < x.size(); ++i) dst[i] = f(src[i]);
  return y;
}

}  // namespace

void bind_plant(py::module_& m) {
  m.attr("TRIG_MAX_ARG") = plant::kTrigMaxArg;
  m.def("det_sin", [](F64 x) { return map_unary(x, plant::det_sin); },
        "the plant's libm-free sine, elementwise");
  m.def("det_cos", [](F64 x) { return map_unary(x, plant::det_cos); },
        "the plant's libm-free cosine, elementwise");
  m.def("det_tanh", [](F64 x) { return map_unary(x, plant::det_tanh); },
        "the plant's libm-free tanh (its Coulomb friction), elementwise");
  m.attr("PLANT_MAX_DELAY_TICKS") = plant::kMaxDelayTicks;
  m.def("plant_simulate_windows", &plant_simulate_windows, py::arg("params"), py::arg("theta0"),
        py::arg("omega0"), py::arg("torque"), py::arg("dt"), py::arg("eps"), py::arg("stride") = 1,
        "sim.plant_model.simulate_windows on the C++ plant: (theta, omega), each (W, N // stride + 1)");
  m.def("plant_model_rk4_step",
        [](double inertia, double gravity_moment, double viscous, double coulomb, double eps,
           double angle_offset, double stiffness, double theta, double omega, double torque,
           double h) {
          const plant::PlantModel p = {inertia, gravity_moment, viscous, coulomb, eps,
                                       angle_offset, 0.0, stiffness};
          const plant::PlantState y = plant::model_rk4_step(p, {theta, omega}, torque, h);
          return py::make_tuple(y.theta, y.omega);
        },
        "one RK4 step of the one plant's model under a constant (delayed) torque");
  m.def("plant_rk4_step", [](double inertia, double gravity_moment, double damping,
                             double stiffness, double theta, double omega, double torque,
                             double h) {
    const plant::PlantState y =
        plant::rk4_step({inertia, gravity_moment, damping, stiffness}, {theta, omega}, torque, h);
    return py::make_tuple(y.theta, y.omega);
  });
  m.def("plant_taylor_step", [](double inertia, double gravity_moment, double damping,
                                double stiffness, double theta, double omega, double torque,
                                double h) {
    plant::TaylorSeries s;
    plant::taylor_series({inertia, gravity_moment, damping, stiffness}, {theta, omega}, torque, &s);
    const plant::PlantState y = plant::taylor_eval(s, h);
    return py::make_tuple(y.theta, y.omega);
  });
  m.def("plant_interval", &plant_interval, py::arg("inertia"), py::arg("gravity_moment"),
        py::arg("damping"), py::arg("stiffness"), py::arg("omega0"), py::arg("torque"),
        py::arg("t_s"), py::arg("crossings"), py::arg("step"), py::arg("horizon"),
        py::arg("integrator") = "taylor",
        "one interval of the event-to-event map: (omega, t) at the closing bottom crossing");
  m.def("run_event_batch", &run_event_batch, py::arg("plants"), py::arg("horizon"),
        py::arg("params"), py::arg("run_plant"), py::arg("run_params"), py::arg("omega0"),
        py::arg("noise"), py::arg("run_noise"), py::arg("periods"), py::arg("step"), py::arg("integrator") = "taylor");
}
