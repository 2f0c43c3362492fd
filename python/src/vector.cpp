// smarttaxi._core.VectorCore / VectorWeatherCore: N Taxi (or weather) envs stepped in lockstep
// with Gymnasium's SyncVectorEnv semantics (autoreset modes next_step, same_step, disabled), the
// loop in C++ without the GIL, writing straight into the NumPy arrays it returns.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cstring>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "common.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"

namespace py = pybind11;
using namespace smarttaxi;

namespace {

enum class Autoreset { next_step, same_step, disabled };

Autoreset parse_autoreset(const std::string& s) {
  if (s == "next_step" || s == "NextStep" || s == "AutoresetMode.NEXT_STEP") return Autoreset::next_step;
  if (s == "same_step" || s == "SameStep" || s == "AutoresetMode.SAME_STEP") return Autoreset::same_step;
  if (s == "disabled" || s == "Disabled" || s == "AutoresetMode.DISABLED") return Autoreset::disabled;
  throw Error("unknown autoreset_mode '" + s + "': expected next_step, same_step or disabled");
}

using python::write_mask_row;

py::array_t<bool> copy_bools(const py::array_t<bool>& a) {
  py::array_t<bool> c(a.size());
  std::memcpy(c.mutable_data(), a.data(), static_cast<std::size_t>(a.size()) * sizeof(bool));
  return c;
}

py::array_t<bool> all_true(py::ssize_t n) {
  py::array_t<bool> a(n);
  std::fill(a.mutable_data(), a.mutable_data() + n, true);
  return a;
}


/// A Taxi sub-env.
struct TaxiSub {
  static constexpr bool kWeather = false;
  TaxiEnv env;
  ResetResult reset(const Seed& seed) { return env.reset(seed); }
  ResetResult reset() { return env.reset(); }
  StepResult step(std::uint32_t a) { return env.step_unchecked(a); }
  void save_state(ByteWriter& w) const { env.save_state(w); }
  void load_state(ByteReader& r) { env.load_state(r); }
};

/// A weather sub-env with its fare meter, as smarttaxi.WeatherTaxiEnv: the observation (the
/// state, or its taxi part weather-blind), and per step the weather, the fare and the income.
/// Pickling replays the episode from its start (a copy of the env at the reset) to rebuild the
/// meter's open trip: no allocation per step (the actions' buffer holds a time limit's worth).
struct WeatherSub {
  static constexpr bool kWeather = true;
  WeatherEnv env;
  FareMeter meter;
  bool blind = false;
  WeatherEnv start;                    // the env right after the episode's reset
  std::vector<std::uint8_t> actions;   // the actions since

  WeatherSub(const WeatherModelPtr& model, bool blind_view, int max_steps)
      : env(model), meter(model->geometry(), model->config().tariff, FareMeter::History::none), blind(blind_view),
        start(model) {
    actions.reserve(static_cast<std::size_t>(std::max(max_steps, 255)) + 1);
  }
  std::uint32_t obs(std::uint32_t s) const { return blind ? s % env.model().taxi_states() : s; }
  ResetResult begin(ResetResult r) {
    start = env;
    actions.clear();
    meter.begin_episode();
    r.obs = obs(r.obs);
    return r;
  }
  ResetResult reset(const Seed& seed) { return begin(env.reset(seed)); }
  ResetResult reset() { return begin(env.reset()); }
  StepResult advance(std::uint32_t a) {
    const std::uint32_t s = env.state();
    const Weather w = env.weather();
    StepResult x = env.step_unchecked(a);
    const std::uint32_t ts = env.model().taxi_states();
    meter.observe(s % ts, a, x.obs % ts, x.terminated, w, env.elapsed_steps());
    x.obs = obs(x.obs);
    return x;
  }
  StepResult step(std::uint32_t a) {
    actions.push_back(static_cast<std::uint8_t>(a));
    return advance(a);
  }
  std::int64_t weather() const { return weather_index(env.weather()); }
  void save_state(ByteWriter& w) const {
    env.save_state(w);
    w.put(static_cast<std::uint8_t>(env.has_reset()));
    if (env.has_reset()) {
      start.save_state(w);
      w.put_vector(actions);
    }
  }
  void load_state(ByteReader& r) {
    WeatherEnv now(env.model_ptr());
    now.load_state(r);
    const bool episode = r.get<std::uint8_t>() != 0;
    if (episode != now.has_reset()) throw Error("a pickled smarttaxi weather vector env is damaged (episode flag)");
    if (episode) {
      start.load_state(r);
      std::vector<std::uint8_t> replay = r.get_vector<std::uint8_t>(std::size_t{1} << 40, false);
      env = start;
      meter.begin_episode();
      for (std::uint8_t a : replay) {
        if (a >= kNumActions) throw Error("a pickled smarttaxi weather vector env is damaged (action out of range)");
        advance(a);
      }
      actions = std::move(replay);
    }
    env = now;
  }
};

/// The extra info values of a weather sub-env's step (none for Taxi).
struct Extra {
  std::int64_t weather = 0;
  double fare = 0;
  double income = 0;
};

/// info["weather"], ["fare"], ["income"] of a weather vector env (int64, float64, float64 as
/// SyncVectorEnv makes them of the sub-envs' int and float values), with their "_" masks.
struct ExtraArrays {
  py::array_t<std::int64_t> weather;
  py::array_t<double> fare;
  py::array_t<double> income;
  explicit ExtraArrays(py::ssize_t n) : weather(n), fare(n), income(n) {
    std::fill(weather.mutable_data(), weather.mutable_data() + n, std::int64_t{0});
    std::fill(fare.mutable_data(), fare.mutable_data() + n, 0.0);
    std::fill(income.mutable_data(), income.mutable_data() + n, 0.0);
  }
  void set(std::size_t i, const Extra& e) {
    weather.mutable_data()[i] = e.weather;
    fare.mutable_data()[i] = e.fare;
    income.mutable_data()[i] = e.income;
  }
  void add_to(py::dict& infos, const py::array_t<bool>& present) const {
    infos["weather"] = weather;
    infos["_weather"] = copy_bools(present);
    infos["fare"] = fare;
    infos["_fare"] = copy_bools(present);
    infos["income"] = income;
    infos["_income"] = copy_bools(present);
  }
};

template <class Sub>
class VectorCoreT {
 public:
  /// Taxi sub-envs.
  VectorCoreT(int num_envs, const std::string& version, bool is_rainy, bool fickle, double rainy_probability,
              double fickle_probability, const std::string& autoreset_mode, int max_episode_steps)
      : mode_(parse_autoreset(autoreset_mode)) {
    check_sizes(num_envs, max_episode_steps);
    const TaxiModelPtr model = make_taxi_model(
        python::taxi_config(version, is_rainy, fickle, rainy_probability, fickle_probability, max_episode_steps));
    envs_.assign(static_cast<std::size_t>(num_envs), Sub{TaxiEnv(model)});
    done_.assign(envs_.size(), 0);
  }
  /// Weather sub-envs of a WeatherTaxiEnv's settings.
  VectorCoreT(int num_envs, const py::dict& settings, const std::string& autoreset_mode, int max_episode_steps)
      : mode_(parse_autoreset(autoreset_mode)) {
    check_sizes(num_envs, max_episode_steps);
    const WeatherModelPtr model = make_weather_model(python::weather_config(settings, max_episode_steps));
    const bool blind = settings["weather_blind"].cast<bool>();
    envs_.assign(static_cast<std::size_t>(num_envs), Sub(model, blind, max_episode_steps));
    done_.assign(envs_.size(), 0);
  }

  int num_envs() const { return static_cast<int>(envs_.size()); }

  /// reset(seed=..., options=...): seed None, an int (sub-env i gets seed + i) or a list.
  py::tuple reset(const py::object& seed, const py::object& reset_mask) {
    const std::size_t n = envs_.size();
    std::vector<std::optional<Seed>> seeds(n);
    if (!seed.is_none()) {
      // A list, a tuple or a 1-d array of seeds (Gymnasium takes any sequence of num_envs).
      const bool array = py::isinstance<py::array>(seed) && seed.cast<py::array>().ndim() == 1;
      if (py::isinstance<py::list>(seed) || py::isinstance<py::tuple>(seed) || array) {
        py::sequence seq = seed;
        if (seq.size() != n) {
          throw py::value_error("If seeds are passed as a list the length must match num_envs=" + std::to_string(n) +
                                " but got length=" + std::to_string(seq.size()) + ".");
        }
        for (std::size_t i = 0; i < n; ++i) {
          if (!seq[i].is_none()) seeds[i] = python::seed_from(seq[i]);
        }
      } else {
        python::seed_from(seed);  // the type check: after it, __index__ gives the int
        py::object base = py::reinterpret_steal<py::object>(PyNumber_Index(seed.ptr()));
        if (!base) throw py::error_already_set();
        for (std::size_t i = 0; i < n; ++i) {
          py::object si = py::reinterpret_steal<py::object>(PyNumber_Add(base.ptr(), py::int_(i).ptr()));
          seeds[i] = Seed::parse(std::string(py::str(si)));
        }
      }
    }
    std::vector<char> which(n, 1);
    if (!reset_mask.is_none()) {
      py::array arr = reset_mask;
      if (!py::isinstance<py::array>(reset_mask)) throw py::type_error("`options['reset_mask']` must be a numpy array");
      if (arr.ndim() != 1 || static_cast<std::size_t>(arr.shape(0)) != n) {
        throw py::value_error("`options['reset_mask']` must have shape `(" + std::to_string(n) + ",)`");
      }
      if (arr.dtype().kind() != 'b') throw py::type_error("`options['reset_mask']` must have `dtype=np.bool_`");
      py::array_t<bool> b = reset_mask;
      bool any = false;
      for (std::size_t i = 0; i < n; ++i) {
        which[i] = b.at(static_cast<py::ssize_t>(i)) ? 1 : 0;
        any = any || which[i];
      }
      if (!any) throw py::value_error("`options['reset_mask']` must contain a boolean array with at least one True value");
    }
    const auto N = static_cast<py::ssize_t>(n);
    py::array_t<double> prob(N);
    py::array_t<std::int8_t> mask({N, static_cast<py::ssize_t>(6)});
    py::array_t<bool> present(N);
    std::fill(prob.mutable_data(), prob.mutable_data() + N, 0.0);
    std::fill(mask.mutable_data(), mask.mutable_data() + N * 6, std::int8_t{0});
    std::fill(present.mutable_data(), present.mutable_data() + N, false);
    std::optional<ExtraArrays> extra;
    if constexpr (Sub::kWeather) extra.emplace(N);
    py::array_t<std::int64_t> obs(N);
    {
      // The sub-envs change under the lock, never while another thread steps them (the lock is
      // taken with the GIL released: a thread waiting for it holds no GIL another one needs).
      const Lock lock(*this);
      if (obs_.empty()) obs_.assign(n, 0);
      for (std::size_t i = 0; i < n; ++i) {
        if (!which[i]) continue;
        const ResetResult r = seeds[i] ? envs_[i].reset(*seeds[i]) : envs_[i].reset();
        obs_[i] = r.obs;
        done_[i] = 0;
        prob.mutable_data()[i] = r.prob;
        write_mask_row(mask.mutable_data() + i * 6, r.action_mask);
        present.mutable_data()[i] = true;
        if constexpr (Sub::kWeather) extra->set(i, Extra{envs_[i].weather(), 0.0, 0.0});
      }
      // The sub-envs not reset keep their current observation (Gymnasium's SyncVectorEnv).
      for (std::size_t i = 0; i < n; ++i) obs.mutable_data()[i] = obs_[i];
    }
    py::dict infos;
    infos["prob"] = prob;
    infos["_prob"] = present;
    infos["action_mask"] = mask;
    infos["_action_mask"] = copy_bools(present);
    if (extra) extra->add_to(infos, present);
    reset_once_ = true;
    return py::make_tuple(obs, infos);
  }

  py::tuple step(const py::object& actions_obj) {
    const std::size_t n = envs_.size();
    const auto N = static_cast<py::ssize_t>(n);
    if (!reset_once_) {
      PyErr_SetString(reset_needed_.ptr(), "Cannot call env.step() before calling env.reset()");
      throw py::error_already_set();
    }
    py::array actions = py::array::ensure(actions_obj);
    if (!actions) throw py::type_error("actions must be an array of ints");
    const char kind = actions.dtype().kind();
    if (kind != 'i' && kind != 'u') {
      throw py::type_error(std::string("actions must be integers in 0..5, got an array of dtype ") +
                           std::string(py::str(actions.dtype())));
    }
    if (actions.ndim() != 1 || actions.shape(0) != N) {
      throw py::value_error("actions must have shape (" + std::to_string(n) + ",), got " +
                            std::string(py::str(py::tuple(actions.attr("shape")))));
    }
    py::array_t<std::int64_t, py::array::c_style | py::array::forcecast> a = actions;
    const std::int64_t* act = a.data();
    for (std::size_t i = 0; i < n; ++i) {
      if (act[i] < 0 || act[i] >= static_cast<std::int64_t>(kNumActions)) {
        throw py::value_error("invalid action " + std::to_string(act[i]) + " for sub-env " + std::to_string(i) +
                              ": actions are 0..5");
      }
    }
    py::array_t<std::int64_t> obs(N);
    py::array_t<double> rew(N);
    py::array_t<bool> term(N);
    py::array_t<bool> trunc(N);
    py::array_t<double> prob(N);
    py::array_t<std::int8_t> mask({N, static_cast<py::ssize_t>(6)});
    std::int64_t* o = obs.mutable_data();
    double* r = rew.mutable_data();
    bool* te = term.mutable_data();
    bool* tr = trunc.mutable_data();
    double* p = prob.mutable_data();
    std::int8_t* mk = mask.mutable_data();
    std::vector<Ended> ended;
    std::optional<ExtraArrays> extra;
    std::int64_t* ew = nullptr;
    double* ef = nullptr;
    double* ei = nullptr;
    if constexpr (Sub::kWeather) {
      extra.emplace(N);
      ew = extra->weather.mutable_data();
      ef = extra->fare.mutable_data();
      ei = extra->income.mutable_data();
    }
    std::size_t ended_before = n;  // disabled mode: the first sub-env stepped after its episode ended
    {
      const Lock lock(*this);
      if (mode_ == Autoreset::disabled) {
        for (std::size_t i = 0; i < n && ended_before == n; ++i) ended_before = done_[i] ? i : n;
      }
      for (std::size_t i = 0; i < n && ended_before == n; ++i) {
        Sub& e = envs_[i];
        if (mode_ == Autoreset::next_step && done_[i]) {
          const ResetResult x = e.reset();
          o[i] = x.obs;
          r[i] = 0.0;
          te[i] = false;
          tr[i] = false;
          p[i] = x.prob;
          write_mask_row(mk + i * 6, x.action_mask);
          if constexpr (Sub::kWeather) {
            ew[i] = e.weather();
            ef[i] = 0.0;
            ei[i] = 0.0;
          }
          done_[i] = 0;
          continue;
        }
        const StepResult x = e.step(static_cast<std::uint32_t>(act[i]));
        Extra xe;
        if constexpr (Sub::kWeather) {
          xe = Extra{e.weather(), static_cast<double>(e.meter.last_fare()) / 100.0,
                     static_cast<double>(e.meter.last_net()) / 100.0};
        }
        r[i] = x.reward;
        te[i] = x.terminated;
        tr[i] = x.truncated;
        done_[i] = (x.terminated || x.truncated) ? 1 : 0;
        if (mode_ == Autoreset::same_step && done_[i]) {
          ended.push_back({i, x.obs, x.prob, x.action_mask, xe});
          const ResetResult y = e.reset();
          o[i] = y.obs;
          p[i] = y.prob;
          write_mask_row(mk + i * 6, y.action_mask);
          if constexpr (Sub::kWeather) {
            ew[i] = e.weather();
            ef[i] = 0.0;
            ei[i] = 0.0;
          }
          done_[i] = 0;
          continue;
        }
        o[i] = x.obs;
        p[i] = x.prob;
        write_mask_row(mk + i * 6, x.action_mask);
        if constexpr (Sub::kWeather) {
          ew[i] = xe.weather;
          ef[i] = xe.fare;
          ei[i] = xe.income;
        }
      }
      // What a later masked reset returns for the sub-envs it does not reset.
      if (ended_before == n) {
        for (std::size_t i = 0; i < n; ++i) obs_[i] = static_cast<std::uint32_t>(o[i]);
      }
    }
    if (ended_before != n) {
      throw py::value_error("sub-env " + std::to_string(ended_before) +
                            " has ended and autoreset_mode is disabled: reset it first with "
                            "reset(options={'reset_mask': mask})");
    }
    py::dict infos;
    if (!ended.empty()) {
      py::array final_obs(py::dtype("O"), std::vector<py::ssize_t>{N});
      // The object array starts as None everywhere, then holds the ended envs' observations.
      py::object none = py::none();
      auto* slots = static_cast<PyObject**>(final_obs.mutable_data());
      for (py::ssize_t i = 0; i < N; ++i) {
        Py_XDECREF(slots[i]);
        Py_INCREF(none.ptr());
        slots[i] = none.ptr();
      }
      py::array_t<bool> has_final(N);
      std::fill(has_final.mutable_data(), has_final.mutable_data() + N, false);
      py::array_t<double> fprob(N);
      std::fill(fprob.mutable_data(), fprob.mutable_data() + N, 0.0);
      py::array_t<std::int8_t> fmask({N, static_cast<py::ssize_t>(6)});
      std::fill(fmask.mutable_data(), fmask.mutable_data() + N * 6, std::int8_t{0});
      for (const Ended& x : ended) {
        py::int_ v(x.obs);
        Py_DECREF(slots[x.i]);
        Py_INCREF(v.ptr());
        slots[x.i] = v.ptr();
        has_final.mutable_data()[x.i] = true;
        fprob.mutable_data()[x.i] = x.prob;
        write_mask_row(fmask.mutable_data() + x.i * 6, x.mask);
      }
      py::dict final_info;
      final_info["prob"] = fprob;
      final_info["_prob"] = copy_bools(has_final);
      final_info["action_mask"] = fmask;
      final_info["_action_mask"] = copy_bools(has_final);
      if constexpr (Sub::kWeather) {
        ExtraArrays fextra(N);
        for (const Ended& x : ended) fextra.set(x.i, x.extra);
        fextra.add_to(final_info, has_final);
      }
      infos["final_obs"] = final_obs;
      infos["_final_obs"] = copy_bools(has_final);
      infos["final_info"] = final_info;
      infos["_final_info"] = has_final;
    }
    infos["prob"] = prob;
    infos["_prob"] = all_true(N);
    infos["action_mask"] = mask;
    infos["_action_mask"] = all_true(N);
    if (extra) extra->add_to(infos, all_true(N));
    return py::make_tuple(obs, rew, term, trunc, infos);
  }

  /// Sub-env i's PCG64 state bytes and episode state, for pickling.
  py::bytes get_state() {
    ByteWriter w;
    {
      const Lock lock(*this);
      w.put(static_cast<std::uint8_t>(reset_once_));
      for (std::size_t i = 0; i < envs_.size(); ++i) {
        envs_[i].save_state(w);
        w.put(static_cast<std::uint8_t>(done_[i]));
        w.put(obs_.empty() ? 0U : obs_[i]);
      }
    }
    return py::bytes(w.bytes());
  }
  void set_state(const py::bytes& b) {
    const std::string s = b;
    const Lock lock(*this);
    ByteReader r(s, "a pickled smarttaxi vector env");
    reset_once_ = r.get<std::uint8_t>() != 0;
    obs_.assign(envs_.size(), 0);
    for (std::size_t i = 0; i < envs_.size(); ++i) {
      envs_[i].load_state(r);
      done_[i] = r.get<std::uint8_t>() != 0 ? 1 : 0;
      obs_[i] = r.get<std::uint32_t>();
    }
    if (!r.at_end()) throw Error("a pickled smarttaxi vector env has trailing data");
  }

  void set_reset_needed(const py::object& cls) { reset_needed_ = cls; }

 private:
  /// The sub-envs' lock, taken with the GIL released (so that two Python threads stepping one
  /// vector env take turns instead of racing), and the GIL taken back after it is released.
  class Lock {
   public:
    explicit Lock(VectorCoreT& v) : lock_(v.mu_) {}

   private:
    py::gil_scoped_release release_;  // first: released before the lock is taken, taken back after
    std::unique_lock<std::mutex> lock_;
  };
  struct Ended {
    std::size_t i;
    std::uint32_t obs;
    double prob;
    std::uint8_t mask;
    Extra extra;
  };

  static void check_sizes(int num_envs, int max_episode_steps) {
    if (num_envs < 1) throw Error("num_envs must be >= 1, got " + std::to_string(num_envs));
    if (max_episode_steps < 0) throw Error("max_episode_steps must be >= 0 (0 = no time limit)");
  }

  Autoreset mode_;
  std::vector<Sub> envs_;
  std::vector<char> done_;
  std::vector<std::uint32_t> obs_;  ///< each sub-env's current observation
  std::mutex mu_;
  bool reset_once_ = false;
  py::object reset_needed_ = py::module_::import("builtins").attr("RuntimeError");
};

using VectorCore = VectorCoreT<TaxiSub>;
using VectorWeatherCore = VectorCoreT<WeatherSub>;

}  // namespace

void bind_vector(py::module_& m) {
  py::class_<VectorCore>(m, "VectorCore")
      .def(py::init([m](int n, const std::string& version, bool rainy, bool fickle, double rp, double fp,
                       const std::string& mode, int max_steps) {
             auto v = std::make_unique<VectorCore>(n, version, rainy, fickle, rp, fp, mode, max_steps);
             v->set_reset_needed(m.attr("ResetNeeded"));
             return v;
           }),
           py::arg("num_envs"), py::arg("version"), py::arg("is_rainy"), py::arg("fickle_passenger"),
           py::arg("rainy_probability"), py::arg("fickle_probability"), py::arg("autoreset_mode"),
           py::arg("max_episode_steps"))
      .def_property_readonly("num_envs", &VectorCore::num_envs)
      .def("reset", &VectorCore::reset, py::arg("seed") = py::none(), py::arg("reset_mask") = py::none())
      .def("step", &VectorCore::step, py::arg("actions"))
      .def("get_state", &VectorCore::get_state)
      .def("set_state", &VectorCore::set_state);
  py::class_<VectorWeatherCore>(m, "VectorWeatherCore")
      .def(py::init([m](int n, const py::dict& settings, const std::string& mode, int max_steps) {
             auto v = std::make_unique<VectorWeatherCore>(n, settings, mode, max_steps);
             v->set_reset_needed(m.attr("ResetNeeded"));
             return v;
           }),
           py::arg("num_envs"), py::arg("settings"), py::arg("autoreset_mode"), py::arg("max_episode_steps"))
      .def_property_readonly("num_envs", &VectorWeatherCore::num_envs)
      .def("reset", &VectorWeatherCore::reset, py::arg("seed") = py::none(), py::arg("reset_mask") = py::none())
      .def("step", &VectorWeatherCore::step, py::arg("actions"))
      .def("get_state", &VectorWeatherCore::get_state)
      .def("set_state", &VectorWeatherCore::set_state);
}
