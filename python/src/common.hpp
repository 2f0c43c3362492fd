// What the binding files of smarttaxi._core share: argument conversion, info arrays and the
// fast step (defined in module.cpp), the env configs of the Python constructors.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <string>

#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi::python {

namespace py = pybind11;

/// The TaxiConfig of the Python constructors' arguments, validated (smarttaxi::Error otherwise).
TaxiConfig taxi_config(const std::string& version, bool is_rainy, bool fickle, double rainy_probability,
                       double fickle_probability, int max_episode_steps);

/// The weather env of a WeatherTaxiEnv's settings (the dict `smarttaxi.WeatherTaxiEnv._settings`:
/// weather "changing"/"sunny"/"rainy"/"snowy", weather_change "step"/"episode", reward
/// "gym"/"income", weather_blind, and the tariff in dollars: flag_drop, per_cell, per_idle_step,
/// surcharge_rainy, surcharge_snowy, tip_share, cost_per_move, illegal_fine), written into a run
/// config as `smart-taxi train --weather ... --config` would (env kind, [weather], [fare], reward).
/// Throws smarttaxi::Error (ValueError) with the setting's name on a bad value.
void apply_weather_settings(const py::dict& settings, RunConfig& config);
/// The WeatherConfig a WeatherEnv of those settings runs with (tariff and reward included).
WeatherConfig weather_config(const py::dict& settings, int max_episode_steps);

/// An action mask (bit a = action a) as Gymnasium's info["action_mask"] row: 6 int8 of 0/1.
inline void write_mask_row(std::int8_t* row, std::uint8_t mask) {
  for (unsigned a = 0; a < 6; ++a) row[a] = static_cast<std::int8_t>((mask >> a) & 1U);
}

/// A Python state id checked against a model (TaxiModel or WeatherModel): Error (ValueError)
/// when negative or past the model's states.
template <class Model>
std::uint32_t checked_state(const Model& model, std::int64_t s) {
  if (s < 0) throw Error("state " + std::to_string(s) + " is out of range");
  model.check_state(static_cast<std::uint64_t>(s));
  return static_cast<std::uint32_t>(s);
}

/// Gymnasium's step result `(obs, reward, terminated, truncated, info)` as a new tuple; it
/// steals the references `obs`, `reward` and `info`.
inline PyObject* step_tuple(PyObject* obs, PyObject* reward, bool terminated, bool truncated, PyObject* info) {
  PyObject* t = PyTuple_New(5);
  PyTuple_SET_ITEM(t, 0, obs);
  PyTuple_SET_ITEM(t, 1, reward);
  PyObject* te = terminated ? Py_True : Py_False;
  PyObject* tr = truncated ? Py_True : Py_False;
  Py_INCREF(te);
  Py_INCREF(tr);
  PyTuple_SET_ITEM(t, 2, te);
  PyTuple_SET_ITEM(t, 3, tr);
  PyTuple_SET_ITEM(t, 4, info);
  return t;
}

/// The tuple of a raw step (`step_raw`'s new reference), or the Python error it set, thrown.
inline py::tuple step_result(PyObject* t) {
  if (t == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::tuple>(t);
}

/// Gymnasium's `lastaction`: None before the first step (-1 here), else the action.
/// Whether `v` is a NumPy floating-point scalar (np.float32, np.float16, ...: np.float64 is also
/// a Python float), which a number setting accepts as a float.
inline bool is_numpy_float(const py::handle& v) {
  static PyObject* floating = py::object(py::module_::import("numpy").attr("floating")).release().ptr();
  return PyObject_IsInstance(v.ptr(), floating) == 1;
}

inline py::object last_action_object(int a) { return a < 0 ? py::object(py::none()) : py::object(py::int_(a)); }

/// smarttaxi._core.ResetNeeded (a RuntimeError), set when the module loads.
extern PyObject* g_reset_needed;

/// A seed from a Python int of any size (or an __index__ object); TypeError for other types,
/// ValueError (smarttaxi::Error) for a negative one.
Seed seed_from(const py::handle& obj);
/// An action id from a Python int or NumPy integer; TypeError for floats (NaN too) and others,
/// ValueError outside 0..5.
std::uint32_t action_from(const py::handle& obj);
/// A new int8 array of 6 for a mask.
py::array_t<std::int8_t> mask_array(std::uint8_t m);
/// info["action_mask"]: one shared read-only array per mask value.
const py::array_t<std::int8_t>& shared_mask_array(std::uint8_t m);
/// Python int of an integral reward, a float otherwise.
py::object reward_object(double r);
/// The generator's state as NumPy's PCG64 bit_generator.state dict.
py::dict pcg64_state_dict(const Pcg64::State& st);

/// The env's generator shared with a NumPy PCG64 bit generator (the env's `np_random`, as
/// Gymnasium's Taxi draws from its own): while linked, a call that draws first takes the NumPy
/// generator's state (what the user or a wrapper drew from `np_random` since) and afterwards
/// leaves its own there, so the two are one stream. Through NumPy's `ctypes.state_address`
/// (its pcg64_state: a pointer to the 128-bit state and increment, then the buffered 32 bits),
/// checked against the bit generator's `state` dict when linked: where the layout is not that,
/// `link` returns false and nothing is shared.
class NumpyPcg64Link {
 public:
  /// Makes `bit_generator` (a numpy.random.PCG64) the env's generator: `rng` takes its state
  /// now. False (and unlinked) if its memory is not the layout above.
  bool link(const py::object& bit_generator, Pcg64& rng);
  void unlink() {
    owner_ = py::object();
    state_ = nullptr;
  }
  /// True if linked to `bit_generator`.
  bool linked_to(const py::handle& bit_generator) const { return state_ != nullptr && owner_.is(bit_generator); }
  /// Before a call that draws: the NumPy generator's state into `rng`.
  void load(Pcg64& rng) const {
    if (state_ != nullptr) [[unlikely]] load_now(rng);
  }
  /// After it: `rng`'s state into the NumPy generator.
  void store(const Pcg64& rng) const {
    if (state_ != nullptr) [[unlikely]] store_now(rng);
  }

 private:
  struct NumpyState;  // numpy/random/src/pcg64/pcg64.h's pcg64_state
  void load_now(Pcg64& rng) const;
  void store_now(const Pcg64& rng) const;
  py::object owner_;
  NumpyState* state_ = nullptr;
};

/// A builtin function `step(action)` calling `fn(core, action)` directly (no pybind11 dispatch):
/// `owner` is the Python object of `core`, kept alive by the function. `fn` returns a new
/// reference, or nullptr with a Python error set (it may also throw: translated here).
using RawStep = PyObject* (*)(void* core, PyObject* action);
py::object make_fast_step(py::object owner, void* core, RawStep fn);

}  // namespace smarttaxi::python
