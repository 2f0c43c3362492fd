// smarttaxi._core: the C++ envs behind the Python package (pybind11). The Python classes in
// smarttaxi/ wrap these with Gymnasium's API; everything that steps runs here, the vector loop
// with the GIL released. Links smarttaxi::core only.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "common.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/deep_plugin.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/render.hpp"
#include "smarttaxi/taxi.hpp"

namespace py = pybind11;
using namespace smarttaxi;

namespace smarttaxi::python {

TaxiConfig taxi_config(const std::string& version, bool is_rainy, bool fickle, double rainy_probability,
                       double fickle_probability, int max_episode_steps) {
  TaxiConfig c;
  c.version = parse_version(version);
  c.is_rainy = is_rainy;
  c.fickle_passenger = fickle;
  c.rainy_probability = rainy_probability;
  c.fickle_probability = fickle_probability;
  c.max_episode_steps = max_episode_steps;
  c.validate();
  return c;
}

}  // namespace smarttaxi::python

namespace smarttaxi::python {

/// Raised for a step before reset (Gymnasium's OrderEnforcing raises ResetNeeded).
PyObject* g_reset_needed = nullptr;

Seed seed_from(const py::handle& obj) {
  if (PyBool_Check(obj.ptr()) || !PyLong_Check(obj.ptr())) {
    if (py::hasattr(obj, "__index__") && !PyFloat_Check(obj.ptr()) && !PyBool_Check(obj.ptr())) {
      // __index__ may still refuse (a NumPy array of shape (1,), of floats, of strings): then
      // the TypeError below, not a call on a null object.
      PyObject* index = PyNumber_Index(obj.ptr());
      if (index != nullptr) return seed_from(py::reinterpret_steal<py::object>(index));
      PyErr_Clear();
    }
    throw py::type_error("seed must be a non-negative int or None, got " +
                         std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  return Seed::parse(std::string(py::str(obj)));  // negative seeds: smarttaxi::Error -> ValueError
}

/// An action id from a Python int or NumPy integer; TypeError for floats (NaN too) and others.
std::uint32_t action_from(const py::handle& obj) {
  PyObject* p = obj.ptr();
  long v = 0;
  if (PyLong_Check(p)) {
    v = PyLong_AsLong(p);
    if (v == -1 && PyErr_Occurred()) {
      PyErr_Clear();
      throw py::value_error("invalid action " + std::string(py::repr(obj)) +
                            ": actions are 0..5 (South, North, East, West, Pickup, Dropoff)");
    }
  } else if (!PyFloat_Check(p) && PyIndex_Check(p) &&
             (!py::isinstance<py::array>(obj) || py::reinterpret_borrow<py::array>(obj).ndim() == 0)) {
    // A NumPy integer, or a 0-d integer array (as a seed is); an array of one action is not an action.
    py::object i = py::reinterpret_steal<py::object>(PyNumber_Index(p));
    if (!i) throw py::error_already_set();
    return action_from(i);
  } else {
    throw py::type_error("action must be an int in 0..5, got " + std::string(py::str(py::type::of(obj).attr("__name__"))) +
                         " " + std::string(py::repr(obj)));
  }
  if (v < 0 || v >= static_cast<long>(kNumActions)) {
    throw py::value_error("invalid action " + std::to_string(v) +
                          ": actions are 0..5 (South, North, East, West, Pickup, Dropoff)");
  }
  return static_cast<std::uint32_t>(v);
}

py::array_t<std::int8_t> mask_array(std::uint8_t m) {
  py::array_t<std::int8_t> out(6);
  write_mask_row(out.mutable_data(), m);
  return out;
}

/// info["action_mask"] of a step: one read-only array per mask value, made once and shared (a new
/// NumPy array per step would cost more than the step; writing into it raises ValueError).
const py::array_t<std::int8_t>& shared_mask_array(std::uint8_t m) {
  static std::array<py::array_t<std::int8_t>, 64>* arrays = [] {
    auto* a = new std::array<py::array_t<std::int8_t>, 64>();  // never freed: outlives the interpreter's teardown order
    for (unsigned i = 0; i < 64; ++i) {
      // An array over an immutable bytes object: NumPy lets setflags(write=True) undo the flag of
      // an array that owns its data (or of its base array), which then changed the mask every
      // env hands out; over bytes it refuses.
      const py::array_t<std::int8_t> values = mask_array(static_cast<std::uint8_t>(i));
      const py::bytes data(reinterpret_cast<const char*>(values.data()), static_cast<std::size_t>(values.size()));
      (*a)[i] = py::module_::import("numpy").attr("frombuffer")(data, "int8").cast<py::array_t<std::int8_t>>();
    }
    return a;
  }();
  return (*arrays)[m];
}

// NumPy's pcg64_state (numpy/random/src/pcg64/pcg64.h, built with a native 128-bit integer):
// a pointer to { state, inc }, then has_uint32 and uinteger. `link` checks it against the dict.
struct NumpyPcg64Link::NumpyState {
  struct Pair {
    detail::pcg_u128 state;
    detail::pcg_u128 inc;
  };
  Pair* pcg_state;
  int has_uint32;
  std::uint32_t uinteger;
};

namespace {
detail::pcg_u128 u128_of(const py::handle& x) {
  const py::int_ v = py::reinterpret_borrow<py::int_>(x);
  const auto lo = static_cast<std::uint64_t>(PyLong_AsUnsignedLongLongMask(v.ptr()));
  const py::object hi_obj = py::reinterpret_steal<py::object>(PyNumber_Rshift(v.ptr(), py::int_(64).ptr()));
  const auto hi = static_cast<std::uint64_t>(PyLong_AsUnsignedLongLongMask(hi_obj.ptr()));
  return (static_cast<detail::pcg_u128>(hi) << 64) | lo;
}
}  // namespace

bool NumpyPcg64Link::link(const py::object& bit_generator, Pcg64& rng) {
  unlink();
  const py::dict d = bit_generator.attr("state");
  if (py::str(d["bit_generator"]).cast<std::string>() != "PCG64") return false;
  const py::dict inner = d["state"];
  Pcg64::State want;
  want.state = u128_of(inner["state"]);
  want.inc = u128_of(inner["inc"]);
  want.has_u32 = d["has_uint32"].cast<int>() != 0;
  want.buffered_u32 = d["uinteger"].cast<std::uint32_t>();
  const auto address = bit_generator.attr("ctypes").attr("state_address").cast<std::uintptr_t>();
  auto* p = reinterpret_cast<NumpyState*>(address);
  if (p == nullptr || p->pcg_state == nullptr || p->pcg_state->state != want.state || p->pcg_state->inc != want.inc ||
      (p->has_uint32 != 0) != want.has_u32 || p->uinteger != want.buffered_u32) {
    return false;
  }
  owner_ = bit_generator;
  state_ = p;
  rng.set_state(want);
  return true;
}

void NumpyPcg64Link::load_now(Pcg64& rng) const {
  rng.set_state({state_->pcg_state->state, state_->pcg_state->inc, state_->has_uint32 != 0, state_->uinteger});
}

void NumpyPcg64Link::store_now(const Pcg64& rng) const {
  const Pcg64::State st = rng.get_state();
  state_->pcg_state->state = st.state;
  state_->pcg_state->inc = st.inc;
  state_->has_uint32 = st.has_u32 ? 1 : 0;
  state_->uinteger = st.buffered_u32;
}

/// Python int of an integral reward, a float otherwise (income rewards).
py::object reward_object(double r) {
  if (std::floor(r) == r && std::fabs(r) < 1e15) return py::int_(static_cast<long long>(r));
  return py::float_(r);
}

py::dict pcg64_state_dict(const Pcg64::State& st) {
  auto u128 = [](detail::pcg_u128 x) {
    py::int_ hi(static_cast<std::uint64_t>(x >> 64));
    py::int_ lo(static_cast<std::uint64_t>(x));
    return py::reinterpret_steal<py::int_>(PyNumber_Or(
        py::reinterpret_steal<py::object>(PyNumber_Lshift(hi.ptr(), py::int_(64).ptr())).ptr(), lo.ptr()));
  };
  py::dict inner;
  inner["state"] = u128(st.state);
  inner["inc"] = u128(st.inc);
  py::dict d;
  d["bit_generator"] = "PCG64";
  d["state"] = inner;
  d["has_uint32"] = static_cast<int>(st.has_u32);
  d["uinteger"] = st.buffered_u32;
  return d;
}

}  // namespace smarttaxi::python

namespace {

using namespace smarttaxi::python;

/// Interned info keys.
struct Keys {
  py::str prob{"prob"};
  py::str action_mask{"action_mask"};
};

class TaxiCore {
 public:
  TaxiCore(const std::string& version, bool is_rainy, bool fickle, double rainy_probability, double fickle_probability,
           int max_episode_steps, const std::string& map)
      : model_(make_taxi_model(
            python::taxi_config(version, is_rainy, fickle, rainy_probability, fickle_probability, max_episode_steps),
            resolve_map_spec(map), 1)),
        env_(model_) {}

  /// (row, col) of each stand, in the map's reading order.
  py::list locs() const {
    py::list out;
    for (int i = 0; i < model_->map().num_locs(); ++i) out.append(py::make_tuple(model_->map().loc(i).first, model_->map().loc(i).second));
    return out;
  }
  /// The map's text, one string per line (Gymnasium's `desc` rows).
  py::list map_lines() const {
    py::list out;
    for (const std::string& line : model_->map().lines()) out.append(line);
    return out;
  }

  py::tuple reset(const py::object& seed) {
    // A seeded reset makes a new generator, as Gymnasium's (the old np_random is no longer the env's).
    if (!seed.is_none()) link_.unlink();
    link_.load(env_.rng());
    const ResetResult r = seed.is_none() ? env_.reset() : env_.reset(seed_from(seed));
    link_.store(env_.rng());
    return py::make_tuple(py::int_(r.obs), info(r.prob, r.action_mask));
  }
  /// Shares the env's generator with a NumPy PCG64 bit generator (NumpyPcg64Link), which is the
  /// env's from now on: reset() without a seed continues it.
  bool link_generator(const py::object& bit_generator) {
    if (!link_.link(bit_generator, env_.rng())) return false;
    env_.adopt_generator();
    return true;
  }
  bool linked_to(const py::handle& bit_generator) const { return link_.linked_to(bit_generator); }

  /// The step as a raw CPython result (a new reference), for fast_step below.
  PyObject* step_raw(PyObject* action) {
    const std::uint32_t a = action_from(action);
    if (!env_.has_reset()) {
      PyErr_SetString(g_reset_needed, "Cannot call env.step() before calling env.reset()");
      return nullptr;
    }
    link_.load(env_.rng());
    const StepResult x = env_.step_unchecked(a);
    link_.store(env_.rng());
    PyObject* d = PyDict_New();
    if (d == nullptr) return nullptr;
    static const Keys keys;
    PyObject* prob = PyFloat_FromDouble(x.prob);
    PyDict_SetItem(d, keys.prob.ptr(), prob);
    Py_DECREF(prob);
    PyDict_SetItem(d, keys.action_mask.ptr(), shared_mask_array(x.action_mask).ptr());
    return step_tuple(PyLong_FromUnsignedLong(x.obs), reward_object(x.reward).release().ptr(), x.terminated,
                      x.truncated, d);
  }

  py::tuple step(const py::handle& action) {
    return step_result(step_raw(action.ptr()));
  }

  std::uint32_t state() const {
    need_reset("s");
    return env_.state();
  }
  void set_state(std::int64_t s) {
    TaxiEnv::Snapshot snap = env_.snapshot();
    snap.state = checked_state(*model_, s);
    snap.has_reset = true;  // Gymnasium: assigning s makes a state to step from
    env_.restore(snap);
  }
  py::object last_action() const {
    return last_action_object(env_.last_action());
  }
  void set_last_action(const py::object& a) {
    TaxiEnv::Snapshot snap = env_.snapshot();
    snap.last_action = a.is_none() ? -1 : static_cast<int>(action_from(a));
    env_.restore(snap);
  }
  int elapsed_steps() const { return env_.elapsed_steps(); }
  bool has_reset() const { return env_.has_reset(); }
  std::uint32_t num_states() const { return env_.num_states(); }

  py::array_t<std::int8_t> action_mask(std::int64_t s) const {
    return mask_array(model_->action_mask(checked_state(*model_, s)));
  }
  std::uint32_t encode(int row, int col, int pass, int dest) const {
    const TaxiMap& m = model_->map();
    if (row < 0 || row >= m.rows() || col < 0 || col >= m.cols() || pass < 0 || pass > m.num_locs() || dest < 0 ||
        dest >= m.num_locs()) {
      throw Error("encode: taxi_row, taxi_col, pass_loc, dest_idx out of range");
    }
    return model_->encode({row, col, pass, dest});
  }
  py::tuple decode(std::int64_t s) const {
    const TaxiState t = model_->decode(checked_state(*model_, s));
    return py::make_tuple(t.row, t.col, t.pass, t.dest);
  }
  /// Gymnasium's P: {s: {a: [(prob, next_state, reward, terminated), ...]}}.
  py::dict transitions() const {
    const TabularMdp& m = model_->mdp();
    py::dict P;
    for (std::uint32_t s = 0; s < m.num_states; ++s) {
      py::dict row;
      for (std::uint32_t a = 0; a < m.num_actions; ++a) {
        py::list entries;
        for (const Outcome& o : m.at(s, a)) {
          entries.append(py::make_tuple(o.prob, py::int_(o.next), reward_object(o.reward), py::bool_(o.terminated)));
        }
        row[py::int_(a)] = entries;
      }
      P[py::int_(s)] = row;
    }
    return P;
  }
  py::array_t<double> initial_state_distrib() const {
    const std::vector<double>& init = model_->mdp().initial;
    py::array_t<double> out(static_cast<py::ssize_t>(init.size()));
    std::memcpy(out.mutable_data(), init.data(), init.size() * sizeof(double));
    return out;
  }
  std::string render_ansi() const {
    need_reset("render()");
    return smarttaxi::render_ansi(*model_, env_.state(), env_.last_action());
  }
  py::array_t<std::uint8_t> render_rgb() const {
    need_reset("render()");
    const RgbImage img = smarttaxi::render_rgb(*model_, env_.state());
    py::array_t<std::uint8_t> out({img.height, img.width, 3});
    std::memcpy(out.mutable_data(), img.pixels.data(), img.pixels.size());
    return out;
  }
  /// The generator's PCG64 state as NumPy's bit_generator.state dict.
  py::dict rng_state() {
    env_.ensure_generator();  // np_random before any reset: seeded from entropy, as Gymnasium's
    link_.load(env_.rng());   // what was drawn from np_random since the last call
    return pcg64_state_dict(env_.rng().get_state());
  }
  /// Everything that changes (generator, state, counters), for pickling.
  py::bytes get_state() {
    link_.load(env_.rng());  // what was drawn from np_random since the last call
    ByteWriter w;
    env_.save_state(w);
    return py::bytes(w.bytes());
  }
  void set_state_bytes(const py::bytes& b) {
    const std::string s = b;
    ByteReader r(s, "a pickled smarttaxi env");
    env_.load_state(r);
    if (!r.at_end()) throw Error("a pickled smarttaxi env has trailing data");
  }

 private:
  NumpyPcg64Link link_;  ///< np_random, where it is NumPy's generator
  void need_reset(const char* what) const {
    if (!env_.has_reset()) {
      PyErr_SetString(g_reset_needed, (std::string("Cannot use ") + what + " before calling env.reset()").c_str());
      throw py::error_already_set();
    }
  }
  py::dict info(double prob, std::uint8_t mask) const {
    static const Keys keys;
    py::dict d;
    d[keys.prob] = py::float_(prob);
    d[keys.action_mask] = shared_mask_array(mask);
    return d;
  }

  TaxiModelPtr model_;
  TaxiEnv env_;
};

/// The C++ env's own step rate, for the Python benchmarks' comparison in the same run: the loop of
/// bench/env_bench.cpp (random actions from a fast generator, reset on termination or truncation).
double cpp_env_steps_per_second(std::int64_t steps) {
  py::gil_scoped_release release;
  TaxiEnv env{TaxiConfig{}};
  FastRng actions(123);
  env.reset(Seed(0));
  std::uint64_t sum = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::int64_t i = 0; i < steps; ++i) {
    const StepResult r = env.step_unchecked(actions.below(6));
    sum += r.obs;
    if (r.terminated || r.truncated) env.reset();
  }
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  volatile std::uint64_t sink = sum;
  (void)sink;
  return static_cast<double>(steps) / dt;
}

}  // namespace

namespace smarttaxi::python {

namespace {

/// What a fast_step function holds: the core's Python object (kept alive), its pointer and step.
struct FastStepTarget {
  PyObject* owner;
  void* core;
  RawStep step;
};

PyObject* fast_step_call(PyObject* capsule, PyObject* action) noexcept {
  auto* target = static_cast<FastStepTarget*>(PyCapsule_GetPointer(capsule, "smarttaxi.fast_step"));
  if (target == nullptr) return nullptr;
  try {
    return target->step(target->core, action);
  } catch (py::error_already_set& e) {
    e.restore();
  } catch (const py::builtin_exception& e) {
    e.set_error();
  } catch (const InternalError& e) {
    PyErr_SetString(PyExc_RuntimeError, e.what());
  } catch (const Error& e) {
    PyErr_SetString(PyExc_ValueError, e.what());
  } catch (const std::exception& e) {
    PyErr_SetString(PyExc_RuntimeError, e.what());
  }
  return nullptr;
}

PyMethodDef kFastStepDef = {"step", reinterpret_cast<PyCFunction>(fast_step_call), METH_O,
                            "step(action) -> (obs, reward, terminated, truncated, info)"};

}  // namespace

/// `core.fast_step()`: a builtin function doing `core.step(action)` without pybind11's
/// dispatch (about half the cost of a step from Python); the envs install it as their `step`.
py::object make_fast_step(py::object owner, void* core, RawStep fn) {
  auto* target = new FastStepTarget{owner.ptr(), core, fn};
  Py_INCREF(target->owner);
  PyObject* capsule = PyCapsule_New(target, "smarttaxi.fast_step", [](PyObject* c) {
    auto* t = static_cast<FastStepTarget*>(PyCapsule_GetPointer(c, "smarttaxi.fast_step"));
    Py_DECREF(t->owner);
    delete t;
  });
  if (capsule == nullptr) throw py::error_already_set();
  PyObject* f = PyCFunction_New(&kFastStepDef, capsule);
  Py_DECREF(capsule);
  if (f == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::object>(f);
}

}  // namespace smarttaxi::python

void bind_vector(py::module_& m);
void bind_train(py::module_& m);
void bind_weather(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "The C++ core of smarttaxi (Gymnasium's Taxi, exact): use the classes in smarttaxi, not these.";
  // dqn and double-dqn: the deep agents' plugin (smarttaxi-deep.so beside this module), loaded
  // by the first train(algo="dqn"), never by an import.
  register_deep_plugin();
  static py::exception<Error> reset_needed_holder(m, "ResetNeeded", PyExc_RuntimeError);
  python::g_reset_needed = reset_needed_holder.ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InternalError& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    } catch (const Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  py::class_<TaxiCore>(m, "TaxiCore")
      .def(py::init<const std::string&, bool, bool, double, double, int, const std::string&>(), py::arg("version"),
           py::arg("is_rainy"), py::arg("fickle_passenger"), py::arg("rainy_probability"), py::arg("fickle_probability"),
           py::arg("max_episode_steps"), py::arg("map") = "taxi5x5")
      .def("locs", &TaxiCore::locs)
      .def("map_lines", &TaxiCore::map_lines)
      .def("reset", &TaxiCore::reset, py::arg("seed") = py::none())
      .def("step", &TaxiCore::step, py::arg("action"))
      .def("fast_step",
           [](py::object self) {
             auto* core = self.cast<TaxiCore*>();
             return python::make_fast_step(std::move(self), core, [](void* c, PyObject* action) {
               return static_cast<TaxiCore*>(c)->step_raw(action);
             });
           })
      .def_property("s", &TaxiCore::state, &TaxiCore::set_state)
      .def_property("lastaction", &TaxiCore::last_action, &TaxiCore::set_last_action)
      .def_property_readonly("elapsed_steps", &TaxiCore::elapsed_steps)
      .def_property_readonly("has_reset", &TaxiCore::has_reset)
      .def_property_readonly("num_states", &TaxiCore::num_states)
      .def("action_mask", &TaxiCore::action_mask)
      .def("encode", &TaxiCore::encode)
      .def("decode", &TaxiCore::decode)
      .def("transitions", &TaxiCore::transitions)
      .def("initial_state_distrib", &TaxiCore::initial_state_distrib)
      .def("render_ansi", &TaxiCore::render_ansi)
      .def("render_rgb", &TaxiCore::render_rgb)
      .def("rng_state", &TaxiCore::rng_state)
      .def("link_generator", &TaxiCore::link_generator, py::arg("bit_generator"))
      .def("linked_to", &TaxiCore::linked_to, py::arg("bit_generator"))
      .def("get_state", &TaxiCore::get_state)
      .def("set_state", &TaxiCore::set_state_bytes);
  m.def("cpp_env_steps_per_second", &cpp_env_steps_per_second, py::arg("steps"),
        "Steps/s of the C++ TaxiEnv alone (random actions, auto-reset), for benchmarks.");
  bind_vector(m);
  bind_train(m);
  bind_weather(m);
}
