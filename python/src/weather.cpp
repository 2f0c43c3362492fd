// smarttaxi._core.WeatherCore: the weather env (WeatherEnv, weather in the state, or its
// weather-blind view) with the fare meter beside it, for smarttaxi.WeatherTaxiEnv. One step is
// the C++ step, the meter's observe and one info dict (prob, action_mask, weather, fare, income),
// as `smart-taxi rollout --weather` prints them.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "common.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/render.hpp"
#include "smarttaxi/weather.hpp"
#include "smarttaxi/weather_masks.hpp"

namespace py = pybind11;
using namespace smarttaxi;

namespace smarttaxi::python {

namespace {

std::string text_setting(const py::dict& d, const char* key) {
  if (!d.contains(key)) throw InternalError(std::string("weather settings lack '") + key + "'");
  return py::str(d[key]);
}

double number_setting(const py::dict& d, const char* key) {
  if (!d.contains(key)) throw InternalError(std::string("weather settings lack '") + key + "'");
  const py::handle v = d[key];
  if (PyBool_Check(v.ptr()) || !(PyFloat_Check(v.ptr()) || PyLong_Check(v.ptr()) || is_numpy_float(v))) {
    throw py::type_error(std::string(key) + " must be a number, got " +
                         std::string(py::str(py::type::of(v).attr("__name__"))));
  }
  return py::float_(py::reinterpret_borrow<py::object>(v)).cast<double>();
}

/// A tariff amount in dollars: finite, >= 0, whole cents.
Cents money_setting(const py::dict& d, const char* key) {
  const double v = number_setting(d, key);
  if (!(v >= 0.0)) {
    throw Error(std::string(key) + " must be a non-negative amount of dollars, got " + std::string(py::repr(d[key])));
  }
  return dollars_to_cents(v, key);
}

}  // namespace

void apply_weather_settings(const py::dict& d, RunConfig& c) {
  const std::string weather = text_setting(d, "weather");
  if (weather == "changing") {
    c.weather.fixed.reset();
  } else if (weather == "sunny" || weather == "rainy" || weather == "snowy") {
    c.weather.fixed = parse_weather(weather);
  } else {
    throw Error("weather must be 'changing', 'sunny', 'rainy' or 'snowy', got '" + weather + "'");
  }
  const std::string change = text_setting(d, "weather_change");
  if (change != "step" && change != "episode") {
    throw Error("weather_change must be 'step' or 'episode', got '" + change + "'");
  }
  c.weather.change = parse_weather_change(change);
  const std::string reward = text_setting(d, "reward");
  if (reward != "gym" && reward != "income") throw Error("reward must be 'gym' or 'income', got '" + reward + "'");
  c.reward = parse_reward_mode(reward);
  c.env_kind = d["weather_blind"].cast<bool>() ? EnvKind::weather_blind : EnvKind::weather;
  Tariff& t = c.tariff;
  t.flag_drop = money_setting(d, "flag_drop");
  t.per_cell = money_setting(d, "per_cell");
  t.per_idle_step = money_setting(d, "per_idle_step");
  t.weather_surcharge[1] = money_setting(d, "surcharge_rainy");
  t.weather_surcharge[2] = money_setting(d, "surcharge_snowy");
  t.cost_per_move = money_setting(d, "cost_per_move");
  t.illegal_fine = money_setting(d, "illegal_fine");
  t.tip_share = number_setting(d, "tip_share");
  if (!(t.tip_share >= 0.0 && t.tip_share <= 1.0)) {
    throw Error("tip_share must be in [0, 1], got " + std::string(py::repr(d["tip_share"])));
  }
  t.validate();
  c.weather.tariff = t;
  c.weather.reward = c.reward;
  c.weather.validate();
}

WeatherConfig weather_config(const py::dict& settings, int max_episode_steps) {
  RunConfig c;
  apply_weather_settings(settings, c);
  WeatherConfig w = c.weather;
  w.tariff = c.tariff;
  w.reward = c.reward;
  w.max_episode_steps = max_episode_steps;
  w.validate();
  return w;
}

}  // namespace smarttaxi::python

namespace {

using namespace smarttaxi::python;

/// The fields WeatherEnv::save_state writes, in its order (to assign `s` and `lastaction`).
struct EnvFields {
  Pcg64::State rng;
  std::uint32_t state = 0;
  std::int32_t last = -1;
  std::int32_t elapsed = 0;
  std::uint8_t has_reset = 0;
  std::uint8_t has_rng = 0;

  static EnvFields of(const WeatherEnv& env) {
    ByteWriter w;
    env.save_state(w);
    ByteReader r(w.bytes(), "a weather env state");
    EnvFields f;
    f.rng = load_pcg64(r);
    f.state = r.get<std::uint32_t>();
    f.last = r.get<std::int32_t>();
    f.elapsed = r.get<std::int32_t>();
    f.has_reset = r.get<std::uint8_t>();
    f.has_rng = r.get<std::uint8_t>();
    SMARTTAXI_CHECK(r.at_end());
    return f;
  }
  void apply_to(WeatherEnv& env) const {
    ByteWriter w;
    save_pcg64(w, rng);
    w.put(state);
    w.put(last);
    w.put(elapsed);
    w.put(has_reset);
    w.put(has_rng);
    ByteReader r(w.bytes(), "a weather env state");
    env.load_state(r);
  }
};

bool all_integral(const TabularMdp& m) {
  for (const Outcome& o : m.outcomes) {
    if (std::floor(o.reward) != o.reward) return false;
  }
  return true;
}

/// Interned info keys.
struct Keys {
  py::str prob{"prob"};
  py::str action_mask{"action_mask"};
  py::str weather{"weather"};
  py::str fare{"fare"};
  py::str income{"income"};
};

class WeatherCore {
 public:
  WeatherCore(const py::dict& settings, int max_episode_steps)
      : model_(make_weather_model(weather_config(settings, max_episode_steps))),
        env_(model_),
        meter_(model_->geometry(), model_->config().tariff, FareMeter::History::none),
        blind_(settings["weather_blind"].cast<bool>()),
        integral_(model_->config().reward == RewardMode::gym && all_integral(model_->mdp())),
        taxi_states_(model_->taxi_states()) {
    if (max_episode_steps < 0) throw Error("max_episode_steps must be >= 0 (0 = no time limit)");
    if (blind_) blind_masks_ = weather_blind_masks(*model_, MaskKind::gym);
    actions_.reserve(256);
  }

  py::tuple reset(const py::object& seed) {
    // A seeded reset makes a new generator, as Gymnasium's (the old np_random is no longer the env's).
    if (!seed.is_none()) link_.unlink();
    link_.load(env_.rng());
    const ResetResult r = seed.is_none() ? env_.reset() : env_.reset(seed_from(seed));
    link_.store(env_.rng());
    rebase();
    return py::make_tuple(py::int_(observation(r.obs)), info(r.prob, r.action_mask, 0, 0));
  }

  /// The step as a raw CPython result (a new reference), for the fast step.
  PyObject* step_raw(PyObject* action) {
    const std::uint32_t a = action_from(action);
    if (!env_.has_reset()) {
      PyErr_SetString(g_reset_needed, "Cannot call env.step() before calling env.reset()");
      return nullptr;
    }
    link_.load(env_.rng());
    const StepResult x = advance(a);
    link_.store(env_.rng());
    actions_.push_back(static_cast<std::uint8_t>(a));
    PyObject* reward = integral_ ? reward_object(x.reward).release().ptr() : PyFloat_FromDouble(x.reward);
    return step_tuple(PyLong_FromUnsignedLong(observation(x.obs)), reward, x.terminated, x.truncated,
                      info(x.prob, x.action_mask, meter_.last_fare(), meter_.last_net()).release().ptr());
  }

  py::tuple step(const py::handle& action) {
    return step_result(step_raw(action.ptr()));
  }

  std::uint32_t state() const {
    need_reset("s");
    return env_.state();
  }
  /// Gymnasium's `env.unwrapped.s = s`: the episode goes on from state s (0..1499, weather
  /// included, in both views); the fare meter starts afresh there (a passenger aboard starts a trip).
  void set_state(std::int64_t s) {
    EnvFields f = EnvFields::of(env_);
    f.state = checked_state(*model_, s);
    f.has_reset = 1;
    f.apply_to(env_);
    rebase();
  }
  py::object last_action() const {
    return last_action_object(env_.last_action());
  }
  void set_last_action(const py::object& a) {
    EnvFields f = EnvFields::of(env_);
    f.last = a.is_none() ? -1 : static_cast<std::int32_t>(action_from(a));
    f.apply_to(env_);
  }
  int weather() const {
    need_reset("weather");
    return weather_index(env_.weather());
  }
  int elapsed_steps() const { return env_.elapsed_steps(); }
  bool has_reset() const { return env_.has_reset(); }
  std::uint32_t num_states() const { return blind_ ? taxi_states_ : model_->num_states(); }

  py::array_t<std::int8_t> action_mask(std::int64_t s) const {
    check_observation(s);
    const auto u = static_cast<std::uint32_t>(s);
    return mask_array(blind_ ? blind_masks_[u] : model_->action_mask(u));
  }
  std::uint32_t encode(int row, int col, int pass, int dest, const py::object& weather) const {
    const TaxiMap& m = model_->geometry().map();
    if (row < 0 || row >= m.rows() || col < 0 || col >= m.cols() || pass < 0 || pass > m.num_locs() || dest < 0 ||
        dest >= m.num_locs()) {
      throw Error("encode: taxi_row, taxi_col, pass_loc, dest_idx out of range");
    }
    const std::uint32_t taxi = model_->geometry().encode({row, col, pass, dest});
    if (blind_) {
      if (!weather.is_none()) throw Error("encode: the weather-blind view's observations have no weather (pass none)");
      return taxi;
    }
    if (weather.is_none()) throw Error("encode: the weather (0 sunny, 1 rainy, 2 snowy, or its name) is part of the state");
    int w = 0;
    if (py::isinstance<py::str>(weather)) {
      w = weather_index(parse_weather(weather.cast<std::string>()));
    } else {
      if (PyBool_Check(weather.ptr()) || !PyIndex_Check(weather.ptr())) {
        throw py::type_error("encode: weather must be 0..2 or 'sunny', 'rainy', 'snowy'");
      }
      const long long v = weather.cast<long long>();
      if (v < 0 || v >= kNumWeathers) throw Error("encode: weather must be 0 (sunny), 1 (rainy) or 2 (snowy)");
      w = static_cast<int>(v);
    }
    return model_->encode(weather_from_index(w), taxi);
  }
  py::tuple decode(std::int64_t s) const {
    check_observation(s);
    const auto u = static_cast<std::uint32_t>(s);
    const TaxiState t = model_->geometry().decode(u % taxi_states_);
    if (blind_) return py::make_tuple(t.row, t.col, t.pass, t.dest);
    return py::make_tuple(t.row, t.col, t.pass, t.dest, weather_index(model_->weather(u)));
  }
  /// P over the 1,500 weather states (the table the env samples).
  py::dict transitions() const {
    const TabularMdp& m = model_->mdp();
    py::dict P;
    for (std::uint32_t s = 0; s < m.num_states; ++s) {
      py::dict row;
      for (std::uint32_t a = 0; a < m.num_actions; ++a) {
        py::list entries;
        for (const Outcome& o : m.at(s, a)) {
          py::object r = integral_ ? reward_object(o.reward) : py::object(py::float_(o.reward));
          entries.append(py::make_tuple(o.prob, py::int_(o.next), r, py::bool_(o.terminated)));
        }
        row[py::int_(a)] = entries;
      }
      P[py::int_(s)] = row;
    }
    return P;
  }
  /// The start distribution over the observations (1,500 states, or 500 summed over the weather).
  py::array_t<double> initial_state_distrib() const {
    const std::vector<double>& init = model_->mdp().initial;
    py::array_t<double> out(static_cast<py::ssize_t>(num_states()));
    double* o = out.mutable_data();
    if (!blind_) {
      std::memcpy(o, init.data(), init.size() * sizeof(double));
    } else {
      std::fill(o, o + taxi_states_, 0.0);
      for (std::uint32_t s = 0; s < init.size(); ++s) o[s % taxi_states_] += init[s];
    }
    return out;
  }
  std::string render_ansi() const {
    need_reset("render()");
    const Weather w = env_.weather();
    return smarttaxi::render_ansi(model_->taxi(w), env_.taxi_state(), env_.last_action()) + "  Weather: " +
           weather_name(w) + "\n";
  }
  py::array_t<std::uint8_t> render_rgb() const {
    need_reset("render()");
    const RgbImage img = smarttaxi::render_rgb(model_->taxi(env_.weather()), env_.taxi_state());
    py::array_t<std::uint8_t> out({img.height, img.width, 3});
    std::memcpy(out.mutable_data(), img.pixels.data(), img.pixels.size());
    return out;
  }
  py::dict rng_state() {
    env_.ensure_generator();  // np_random before any reset: seeded from entropy, as Gymnasium's
    link_.load(env_.rng());   // what was drawn from np_random since the last call
    return pcg64_state_dict(env_.rng().get_state());
  }

  /// Everything that changes, for pickling: the env, and (after a reset) the env at the
  /// episode's start with the actions since, which replayed give the meter's open trip again.
  py::bytes get_state() {
    link_.load(env_.rng());  // what was drawn from np_random since the last call
    ByteWriter w;
    env_.save_state(w);
    w.put(static_cast<std::uint8_t>(env_.has_reset()));
    if (env_.has_reset()) {
      w.put_string(base_);
      w.put_vector(actions_);
    }
    return py::bytes(w.bytes());
  }
  void set_state_bytes(const py::bytes& b) {
    const std::string s = b;
    ByteReader r(s, "a pickled smarttaxi weather env");
    WeatherEnv now(model_);
    now.load_state(r);
    const bool has_episode = r.get<std::uint8_t>() != 0;
    if (has_episode != now.has_reset()) throw Error("a pickled smarttaxi weather env is damaged (episode flag)");
    if (has_episode) {
      std::string base = r.get_string();
      std::vector<std::uint8_t> actions = r.get_vector<std::uint8_t>(std::size_t{1} << 40, false);
      if (!r.at_end()) throw Error("a pickled smarttaxi weather env has trailing data");
      ByteReader br(base, "a pickled smarttaxi weather env (episode start)");
      env_.load_state(br);
      if (!env_.has_reset()) throw Error("a pickled smarttaxi weather env is damaged (episode start before reset)");
      rebase();
      for (std::uint8_t a : actions) {
        if (a >= kNumActions) throw Error("a pickled smarttaxi weather env is damaged (action out of range)");
        advance(a);
      }
      actions_ = std::move(actions);
    } else if (!r.at_end()) {
      throw Error("a pickled smarttaxi weather env has trailing data");
    }
    ByteWriter w;
    now.save_state(w);
    ByteReader nr(w.bytes(), "a pickled smarttaxi weather env");
    env_.load_state(nr);
  }

  /// Shares the env's generator with a NumPy PCG64 bit generator (NumpyPcg64Link).
  bool link_generator(const py::object& bit_generator) {  // as TaxiCore's
    if (!link_.link(bit_generator, env_.rng())) return false;
    env_.adopt_generator();
    return true;
  }
  bool linked_to(const py::handle& bit_generator) const { return link_.linked_to(bit_generator); }

 private:
  NumpyPcg64Link link_;  ///< np_random, where it is NumPy's generator
  std::uint32_t observation(std::uint32_t s) const { return blind_ ? s % taxi_states_ : s; }

  /// One step of the env with the meter watching (the weather of the step: before it).
  StepResult advance(std::uint32_t a) {
    const std::uint32_t s = env_.state();
    const Weather w = model_->weather(s);
    const StepResult x = env_.step_unchecked(a);
    meter_.observe(s % taxi_states_, a, x.obs % taxi_states_, x.terminated, w, env_.elapsed_steps());
    return x;
  }

  /// A new episode of the meter from the env's current state (after reset or an assignment of s);
  /// a passenger already aboard (an assigned state) starts a trip here.
  void rebase() {
    ByteWriter w;
    env_.save_state(w);
    base_ = w.bytes();
    actions_.clear();
    meter_.begin_episode();
    const TaxiModel& geo = model_->geometry();
    const std::uint32_t ts = env_.taxi_state();
    if (geo.on_board(ts)) {
      TaxiState waiting = geo.decode(ts);
      waiting.pass = 0;
      meter_.observe(geo.encode(waiting), 4, ts, false, env_.weather(), env_.elapsed_steps());
    }
  }

  void check_observation(std::int64_t s) const {
    if (s < 0 || s >= static_cast<std::int64_t>(num_states())) {
      throw Error("state " + std::to_string(s) + " is out of range: observations are 0.." +
                  std::to_string(num_states() - 1));
    }
  }
  void need_reset(const char* what) const {
    if (!env_.has_reset()) {
      PyErr_SetString(g_reset_needed, (std::string("Cannot use ") + what + " before calling env.reset()").c_str());
      throw py::error_already_set();
    }
  }
  py::dict info(double prob, std::uint8_t mask, Cents fare, Cents net) const {
    static const Keys keys;
    py::dict d;
    d[keys.prob] = py::float_(prob);
    d[keys.action_mask] = shared_mask_array(mask);
    d[keys.weather] = py::int_(weather_index(env_.weather()));
    d[keys.fare] = py::float_(static_cast<double>(fare) / 100.0);
    d[keys.income] = py::float_(static_cast<double>(net) / 100.0);
    return d;
  }

  WeatherModelPtr model_;
  WeatherEnv env_;
  FareMeter meter_;
  bool blind_;
  bool integral_;
  std::uint32_t taxi_states_;
  ActionMasks blind_masks_;
  std::string base_;                  // the env at the episode's start (save_state)
  std::vector<std::uint8_t> actions_; // actions since then
};

}  // namespace

void bind_weather(py::module_& m) {
  py::class_<WeatherCore>(m, "WeatherCore")
      .def(py::init<const py::dict&, int>(), py::arg("settings"), py::arg("max_episode_steps"))
      .def("reset", &WeatherCore::reset, py::arg("seed") = py::none())
      .def("step", &WeatherCore::step, py::arg("action"))
      .def("fast_step",
           [](py::object self) {
             auto* core = self.cast<WeatherCore*>();
             return make_fast_step(std::move(self), core, [](void* c, PyObject* action) {
               return static_cast<WeatherCore*>(c)->step_raw(action);
             });
           })
      .def_property("s", &WeatherCore::state, &WeatherCore::set_state)
      .def_property("lastaction", &WeatherCore::last_action, &WeatherCore::set_last_action)
      .def_property_readonly("weather", &WeatherCore::weather)
      .def_property_readonly("elapsed_steps", &WeatherCore::elapsed_steps)
      .def_property_readonly("has_reset", &WeatherCore::has_reset)
      .def_property_readonly("num_states", &WeatherCore::num_states)
      .def("action_mask", &WeatherCore::action_mask)
      .def("encode", &WeatherCore::encode, py::arg("row"), py::arg("col"), py::arg("pass_loc"), py::arg("dest"),
           py::arg("weather") = py::none())
      .def("decode", &WeatherCore::decode)
      .def("transitions", &WeatherCore::transitions)
      .def("initial_state_distrib", &WeatherCore::initial_state_distrib)
      .def("render_ansi", &WeatherCore::render_ansi)
      .def("render_rgb", &WeatherCore::render_rgb)
      .def("rng_state", &WeatherCore::rng_state)
      .def("link_generator", &WeatherCore::link_generator, py::arg("bit_generator"))
      .def("linked_to", &WeatherCore::linked_to, py::arg("bit_generator"))
      .def("get_state", &WeatherCore::get_state)
      .def("set_state", &WeatherCore::set_state_bytes);
}
