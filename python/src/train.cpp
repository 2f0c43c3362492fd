// smarttaxi._core.train / solve / evaluate: the core's one training path (TrainingSession, the
// algorithm registry's presets) and its exact evaluation, for Python. Long calls release the GIL;
// Ctrl-C stops a training at an episode boundary and raises KeyboardInterrupt.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/config_fields.hpp"
#include "smarttaxi/deep_plugin.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"
#include "smarttaxi/weather_study.hpp"

#include "common.hpp"

namespace py = pybind11;
using namespace smarttaxi;

namespace {

/// The run config's env part of a Python env's spec (smarttaxi.training._env_spec): {"kind":
/// "taxi", "version", "is_rainy", "fickle_passenger", "map" (optional: taxi5x5)} or {"kind":
/// "weather", the WeatherTaxiEnv's settings}.
RunConfig env_config(const py::dict& env) {
  RunConfig c;
  const std::string kind = py::str(env["kind"]);
  if (kind == "taxi") {
    c.taxi.version = parse_version(env["version"].cast<std::string>());
    c.taxi.is_rainy = env["is_rainy"].cast<bool>();
    c.taxi.fickle_passenger = env["fickle_passenger"].cast<bool>();
    if (env.contains("rainy_probability")) c.taxi.rainy_probability = env["rainy_probability"].cast<double>();
    if (env.contains("fickle_probability")) c.taxi.fickle_probability = env["fickle_probability"].cast<double>();
    // A file's map as its text (what the env built itself from; config.toml keeps the text too).
    if (env.contains("map")) c.map = resolve_map_spec(env["map"].cast<std::string>());
  } else if (kind == "weather") {
    python::apply_weather_settings(env, c);
  } else {
    throw InternalError("unknown env kind '" + kind + "'");
  }
  if (env.contains("max_episode_steps")) {
    // The env's TimeLimit, as --max-steps (its bounds checked there).
    const ConfigField& f = flag_field("--max-steps");
    const FieldValue v = std::int64_t{env["max_episode_steps"].cast<std::int64_t>()};
    check_field_value(f, v, "max_episode_steps");
    f.apply_flag(c, v);
  }
  return c;
}

/// The env's table, as TrainingSession builds it (for solve and evaluate).
TabularMdp env_table(const RunConfig& c) {
  if (c.env_kind == EnvKind::taxi) return make_run_taxi_model(c)->mdp();
  return WeatherModel(c.weather_env_config()).mdp();
}

double number(const py::handle& v, const std::string& name) {
  // A 0-d array (np.array(5)) is the number it holds, as an action or a seed is; a longer one is not.
  if (py::isinstance<py::array>(v) && py::reinterpret_borrow<py::array>(v).ndim() == 0) {
    return number(v.attr("item")(), name);
  }
  PyObject* p = v.ptr();
  const bool integer = PyLong_Check(p) || (PyIndex_Check(p) && !PyFloat_Check(p) && !py::isinstance<py::array>(v));  // NumPy integers too
  // A bool (Python's or NumPy's bool_, which has __index__) is not a number of episodes.
  if (PyBool_Check(p) || !(PyFloat_Check(p) || integer || python::is_numpy_float(v)) ||
      py::str(py::type::of(v).attr("__name__")).cast<std::string>() == "bool_") {
    throw py::type_error(name + " must be a number, got " + std::string(py::str(py::type::of(v).attr("__name__"))));
  }
  if (integer && !PyLong_Check(p)) return py::reinterpret_steal<py::object>(PyNumber_Index(p)).cast<double>();
  if (!PyFloat_Check(p)) return py::float_(py::reinterpret_borrow<py::object>(v)).cast<double>();  // np.float32
  return v.cast<double>();
}

/// A whole number in `field`'s bounds (a float that is whole is accepted: 50.0).
std::int64_t whole(const py::handle& v, const std::string& name, const ConfigField& field) {
  const double x = number(v, name);
  if (!(x >= static_cast<double>(field.bounds.ilo) && x <= static_cast<double>(field.bounds.ihi)) || x != std::floor(x)) {
    throw py::value_error(name + " must be a whole number in " + field.bounds.text + ", got " + std::string(py::repr(v)));
  }
  return static_cast<std::int64_t>(x);
}

/// A schedule from a Python dict with config.toml's keys ({"kind": "exponential", "start": 1.0,
/// "decay": 0.99, "floor": 0.01} or {"kind": "linear", ..., "episodes": 200}), on top of `s`
/// (the preset's), as the TOML reader reads a schedule table.
Schedule schedule_of(const py::dict& d, const std::string& name, Schedule s) {
  const Schedule::Kind before = s.kind;
  for (const auto& [k, v] : d) {
    const std::string key = py::str(k);
    if (key == "kind") {
      if (!py::isinstance<py::str>(v)) throw py::type_error(name + "['kind'] must be a string");
      s.kind = parse_schedule_kind(v.cast<std::string>());
    } else if (key == "start") {
      s.start = number(v, name + "['start']");
    } else if (key == "floor") {
      s.floor = number(v, name + "['floor']");
    } else if (key == "decay") {
      s.decay = number(v, name + "['decay']");
    } else if (key == "episodes") {
      const double x = number(v, name + "['episodes']");
      if (!(x >= 1 && x <= 1e15) || x != std::floor(x)) {
        throw py::value_error(name + "['episodes'] must be a whole number >= 1, got " + std::string(py::repr(v)));
      }
      s.episodes = static_cast<std::int64_t>(x);
    } else {
      throw py::value_error(name + ": unknown schedule key '" + key + "' (expected kind, start, floor, decay, episodes)");
    }
  }
  if (const char* need = s.missing_after_kind_change(before, d.contains("floor"), d.contains("decay"), d.contains("episodes"))) {
    throw py::value_error(name + " is " + (s.kind == Schedule::Kind::exponential ? "exponential" : "linear") +
                          " here and the preset's is not: give its " + need +
                          " too (a kind of its own takes none of the preset's settings)");
  }
  if (s.kind == Schedule::Kind::constant) s.floor = s.start;
  return s;
}

/// The field a keyword parameter names: its [agent] key (lambda_ for lambda), step_cap or
/// start_order of [train], or a flag of its own (epsilon_decay = --epsilon-decay, epsilon_min);
/// nullptr for an algorithm's own parameter or an unknown name.
const ConfigField* param_field(const std::string& name) {
  if (name == "algo") return nullptr;
  const std::string key = name == "lambda_" ? "lambda" : name;
  if (const ConfigField* f = find_field("agent", key)) return f;
  if (key == "step_cap" || key == "start_order") return find_field("train", key);
  if (key == "epsilon_decay") return find_flag("--epsilon-decay");
  if (key == "epsilon_min") return find_flag("--epsilon-min");
  return nullptr;
}

/// Sets field `f` from a keyword parameter as its command-line flag does (a number for a
/// schedule keeps its kind and sets its start: epsilon=0.5 on the paper preset still decays, as
/// --epsilon 0.5 does), or a schedule from a dict, as config.toml's table.
void set_field(RunConfig& c, const ConfigField& f, const std::string& name, const py::handle& v) {
  FieldValue value;
  const FieldType type = f.type == FieldType::schedule && !py::isinstance<py::dict>(v) ? f.flag_type() : f.type;
  switch (type) {
    case FieldType::flag:
    case FieldType::boolean:
      if (!PyBool_Check(v.ptr())) throw py::type_error(name + " must be True or False");
      value = v.cast<bool>();
      break;
    case FieldType::integer: value = whole(v, name, f); break;
    case FieldType::number: value = number(v, name); break;
    case FieldType::schedule: value = schedule_of(v.cast<py::dict>(), name, std::get<Schedule>(f.get(c))); break;
    case FieldType::choice:
      if (!py::isinstance<py::str>(v)) throw py::type_error(name + " must be a string");
      value = v.cast<std::string>();
      break;
  }
  if (type == FieldType::schedule) {
    check_field_value(f, value, name);  // smarttaxi::Error: ValueError, naming the bound
    f.set(c, value);
  } else {
    // A flag's value is checked as the CLI checks it (the schedule's start for a number).
    check_field_value(f, type == f.type ? value : FieldValue(Schedule::constant(std::get<double>(value))), name);
    try {
      f.apply_flag(c, value);
    } catch (const Error& e) {
      // The flags' own refusals name the flags: name the keywords instead.
      std::string m = e.what();
      for (const auto& [flag, kw] : {std::pair{"--epsilon-decay", "epsilon_decay"}, std::pair{"--epsilon-min", "epsilon_min"}}) {
        for (std::size_t at = m.find(flag); at != std::string::npos; at = m.find(flag, at)) m.replace(at, std::strlen(flag), kw);
      }
      throw py::value_error(m);
    }
  }
}

/// Sets the keyword parameters in the order of the field table, as the CLI applies its flags
/// (epsilon, then epsilon_decay, then epsilon_min, whatever order the keywords came in), then
/// the algorithm's own.
void set_params(RunConfig& c, const py::dict& params) {
  std::vector<std::pair<std::string, py::handle>> own;
  std::vector<std::pair<const ConfigField*, std::pair<std::string, py::handle>>> fields;
  const AlgorithmInfo& info = find_algorithm(c.agent.algo);
  for (const auto& [k, v] : params) {
    const std::string name = k.cast<std::string>();
    if (name == "max_steps") {
      // The CLI's --max-steps is the env's time limit; the training cut this name meant is step_cap.
      throw py::value_error("max_steps is now step_cap (each training episode cut after this many steps, below the "
                            "env's 200-step time limit)");
    }
    if (const ConfigField* f = param_field(name)) {
      // As the CLI refuses --planning-steps for q-learning: a setting the algorithm does not
      // read was silently dropped (smarttaxi::Error: a ValueError).
      if (!f->algorithm_param().empty()) check_field_read_by(*f, {info.name}, name);
      fields.push_back({f, {name, v}});
      continue;
    }
    bool found = false;
    for (const ParamInfo& p : info.params) found = found || (p.own && p.name == name);
    if (found) {
      own.emplace_back(name, v);
      continue;
    }
    // The names this algorithm takes: a shared setting it reads (or one every run has), and its own.
    std::string known;
    auto add = [&](const std::string& keyword) {
      const ConfigField* f = param_field(keyword);
      if (f != nullptr && (f->algorithm_param().empty() || info.reads(f->algorithm_param()))) {
        known += (known.empty() ? "" : ", ") + keyword;
      }
    };
    for (const ConfigField& field : config_fields()) {
      if (field.table == std::string("agent") && field.get && field.key != std::string("algo")) {
        add(field.key == std::string("lambda") ? "lambda_" : field.key);
      }
    }
    for (const char* extra : {"epsilon_decay", "epsilon_min", "step_cap", "start_order"}) add(extra);
    for (const ParamInfo& p : info.params) {
      if (p.own) known += ", " + p.name;
    }
    throw py::value_error("unknown parameter '" + name + "' for " + c.agent.algo + ": expected one of " + known);
  }
  const std::vector<ConfigField>& all = config_fields();
  const auto index = [&](const ConfigField* f) { return f - all.data(); };
  std::stable_sort(fields.begin(), fields.end(), [&](const auto& x, const auto& y) { return index(x.first) < index(y.first); });
  for (const auto& [f, nv] : fields) set_field(c, *f, nv.first, nv.second);
  for (const auto& [name, v] : own) c.agent.params[name] = number(v, name);
}

template <class T>
py::array_t<T> to_array(const std::vector<T>& v) {
  py::array_t<T> out(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(T));
  return out;
}

py::array_t<double> q_array(const QTable& q) {
  py::array_t<double> out({static_cast<py::ssize_t>(q.num_states()), static_cast<py::ssize_t>(q.num_actions())});
  std::memcpy(out.mutable_data(), q.values().data(), q.values().size() * sizeof(double));
  return out;
}

py::dict assessment_dict(const Assessment& a) {
  py::dict d;
  d["optimum"] = a.optimum;
  d["exact_return"] = a.exact_return;
  d["gap"] = a.gap;
  d["num_starts"] = a.num_starts;
  d["num_optimal"] = a.num_optimal;
  d["optimal"] = a.optimal();
  d["deterministic"] = a.deterministic;
  if (a.sampled.episodes > 0) {
    d["sampled_mean_return"] = a.sampled.mean;
    d["sampled_ci95_half_width"] = a.sampled.half_width;
    d["sampled_episodes"] = a.sampled.episodes;
  }
  return d;
}

/// The weather env's exact income figures of a policy (over the observations: 1,500, or 500
/// weather-blind, lifted) within the time limit: WeatherEvaluator, as `smart-taxi bench weather`.
void add_income_figures(py::dict& d, const RunConfig& c, const Policy& policy) {
  if (c.env_kind == EnvKind::taxi) return;
  const WeatherModel model(c.weather_env_config());
  const WeatherEvaluator ev(model, c.weather.max_episode_steps > 0 ? c.weather.max_episode_steps : 200);
  const Policy full = policy.size() == model.num_states() ? policy : lift_blind_policy(policy, model);
  const PolicyFigures f = ev.evaluate(full);
  d["income_per_episode"] = f.income;
  d["trips_per_episode"] = f.trips;
  d["steps_per_episode"] = f.steps;
  d["net_per_100_steps"] = f.net_per_100_steps();
  py::dict by;
  for (int w = 0; w < kNumWeathers; ++w) {
    py::dict x;
    x["return"] = f.ret_by_weather[static_cast<std::size_t>(w)];
    x["income_per_trip"] = f.income_per_trip[static_cast<std::size_t>(w)];
    by[weather_name(weather_from_index(w))] = x;
  }
  d["by_weather"] = by;
}

double dollars(Cents c) { return static_cast<double>(c) / 100.0; }

/// The meter's totals as summary.json's "income" writes them.
py::dict totals_dict(const IncomeTotals& t) {
  py::dict d;
  d["steps"] = t.steps;
  d["trips"] = t.trips;
  d["unpaid_trips"] = t.unpaid_trips;
  d["fare"] = dollars(t.fare);
  d["cost"] = dollars(t.cost);
  d["net"] = dollars(t.net());
  d["net_per_trip"] = t.trips > 0 ? py::object(py::float_(dollars(t.net()) / static_cast<double>(t.trips))) : py::object(py::none());
  d["net_per_100_steps"] = t.net_per_100_steps() / 100.0;
  return d;
}

struct Records {
  std::vector<std::int64_t> episode;
  std::vector<std::uint32_t> start;
  std::vector<double> ret;
  std::vector<std::int32_t> steps, penalties, weather;
  std::vector<std::uint8_t> success, truncated;
  std::vector<double> epsilon, alpha, fare, cost, income;
  void add(const EpisodeMetrics& m) {
    episode.push_back(m.rec.episode);
    start.push_back(m.rec.start);
    ret.push_back(m.rec.ret);
    steps.push_back(m.rec.steps);
    penalties.push_back(m.rec.penalties);
    success.push_back(m.rec.success ? 1 : 0);
    truncated.push_back(m.rec.truncated ? 1 : 0);
    epsilon.push_back(m.rec.epsilon);
    alpha.push_back(m.rec.alpha);
    fare.push_back(static_cast<double>(m.fare) / 100.0);
    cost.push_back(static_cast<double>(m.cost) / 100.0);
    income.push_back(static_cast<double>(m.fare - m.cost) / 100.0);  // metrics.csv's income, exactly
    weather.push_back(m.weather);
  }
  py::dict arrays() const {
    py::dict d;
    d["episode"] = to_array(episode);
    d["return"] = to_array(ret);
    d["steps"] = to_array(steps);
    d["penalties"] = to_array(penalties);
    d["success"] = to_array(success).attr("astype")("bool");
    d["truncated"] = to_array(truncated).attr("astype")("bool");
    d["epsilon"] = to_array(epsilon);
    d["alpha"] = to_array(alpha);
    d["fare"] = to_array(fare);
    d["cost"] = to_array(cost);
    d["income"] = to_array(income);
    d["weather"] = to_array(weather);
    d["start"] = to_array(start);
    return d;
  }
};

/// Trains through TrainingSession: the preset of `algo` on the env, `params` on top.
py::dict py_train(const std::string& algo, const std::string& preset, const py::dict& env, py::object episodes,
                  std::uint64_t seed, py::object agent_seed, const py::dict& params, py::object callback) {
  RunConfig c = env_config(env);
  const AlgorithmInfo& info = find_algorithm(algo);
  if (info.kind != AlgoKind::learning) {
    throw py::value_error(info.name + " is a " + algo_kind_name(info.kind) +
                          ", not a learning agent: smarttaxi.solve gives the exact optimum (value iteration), and `smart-taxi "
                          "solve --algo` runs policy iteration");
  }
  const Preset p = make_preset(preset, info.name, c.stochastic());
  c.preset = preset;
  c.agent = p.agent;
  c.train = p.train;
  c.train.env_seed = seed;
  c.train.agent_seed = agent_seed.is_none() ? seed : agent_seed.cast<std::uint64_t>();
  if (!episodes.is_none()) c.train.episodes = whole(episodes, "episodes", *find_field("train", "episodes"));
  set_params(c, params);
  if (!params.empty()) c.preset = "custom";
  c.validate();
  c.check_new_run();
  TrainingSession s(c);
  s.track_first_optimal(1);
  Records rec;
  bool interrupted = false;
  bool stopped_by_callback = false;
  std::exception_ptr callback_error;
  {
    py::gil_scoped_release release;
    std::int64_t n = 0;
    s.run_while(c.train.episodes, [&](const EpisodeMetrics& m) {
      rec.add(m);
      ++n;
      if (!callback.is_none() || n % 256 == 0) {
        py::gil_scoped_acquire acquire;
        if (PyErr_CheckSignals() != 0) {
          PyErr_Clear();
          interrupted = true;
          return false;
        }
        if (!callback.is_none()) {
          try {
            py::object r = callback(py::int_(m.rec.episode), m.rec.ret, m.rec.steps);
            // None or True goes on, False stops (NumPy's bools too); anything else is a mistake
            // (0 and "" stopped or failed in pybind11's cast before).
            const bool is_bool = PyBool_Check(r.ptr()) || py::str(py::type::of(r).attr("__name__")).cast<std::string>() == "bool_";
            if (!r.is_none() && !is_bool) {
              throw py::type_error("the callback returns None, True or False (False stops), got " +
                                   std::string(py::str(py::type::of(r).attr("__name__"))));
            }
            if (!r.is_none() && !r.cast<bool>()) {
              stopped_by_callback = true;
              return false;
            }
          } catch (...) {
            callback_error = std::current_exception();
            return false;
          }
        }
      }
      return true;
    });
  }
  if (callback_error) std::rethrow_exception(callback_error);
  if (interrupted) {
    PyErr_SetString(PyExc_KeyboardInterrupt, ("training stopped after " + std::to_string(rec.episode.size()) +
                                              " episodes (Ctrl-C)").c_str());
    throw py::error_already_set();
  }
  const Policy pol = s.greedy();
  const Assessment a = assess_policy(c, s.mdp(), pol);
  py::dict out;
  out["algo"] = c.agent.algo;
  out["config"] = to_toml(c);
  out["q_table"] = q_array(exploit_view(s.q(), s.exploit_masks()));
  out["q_values"] = q_array(s.q());
  out["policy"] = to_array(std::vector<std::uint32_t>(pol.begin(), pol.end())).attr("astype")("int64");
  out["metrics"] = rec.arrays();
  py::dict evaluation = assessment_dict(a);
  add_income_figures(evaluation, c, pol);
  out["evaluation"] = evaluation;
  py::dict income = totals_dict(s.meter().cumulative());
  if (c.env_kind != EnvKind::taxi) {
    py::dict by;
    for (int w = 0; w < kNumWeathers; ++w) {
      by[weather_name(weather_from_index(w))] = totals_dict(s.meter().by_weather()[static_cast<std::size_t>(w)]);
    }
    income["by_weather"] = by;
  }
  out["income"] = income;
  out["first_optimal_episode"] = s.first_optimal_episode();
  out["steps_to_optimal"] = s.steps_to_optimal();
  out["train_seconds"] = s.train_seconds();
  out["stopped"] = stopped_by_callback;
  return out;
}

py::dict py_solve(const py::dict& env) {
  const RunConfig c = env_config(env);
  const TabularMdp mdp = env_table(c);
  py::gil_scoped_release release;
  const Optimum& o = optimum_for(c, mdp);
  py::gil_scoped_acquire acquire;
  py::dict d;
  d["v"] = to_array(o.v);
  d["policy"] = to_array(std::vector<std::uint32_t>(o.policy.begin(), o.policy.end())).attr("astype")("int64");
  d["optimum"] = o.mean;
  d["deterministic"] = o.deterministic;
  return d;
}

py::dict py_evaluate(py::array_t<std::int64_t, py::array::c_style | py::array::forcecast> policy, const py::dict& env) {
  const RunConfig c = env_config(env);
  const TabularMdp mdp = env_table(c);
  // The agent's observations: the table's states (500 on Taxi-v3, 7,200 on taxi10x10, 1,500 on
  // the weather env), 500 in the weather-blind view.
  const std::uint32_t S = c.env_kind == EnvKind::weather_blind ? 500 : mdp.num_states;
  if (policy.ndim() != 1 || static_cast<std::uint32_t>(policy.shape(0)) != S) {
    throw py::value_error("a policy is one action per observation: shape (" + std::to_string(S) + ",)");
  }
  Policy p(S);
  for (std::uint32_t s = 0; s < S; ++s) {
    const std::int64_t a = policy.at(s);
    if (a < 0 || a >= static_cast<std::int64_t>(kNumActions)) {
      throw py::value_error("policy[" + std::to_string(s) + "] = " + std::to_string(a) + ": actions are 0..5");
    }
    p[s] = static_cast<std::uint32_t>(a);
  }
  py::dict d;
  {
    py::gil_scoped_release release;
    const Assessment a = assess_policy(c, mdp, p);
    py::gil_scoped_acquire acquire;
    d = assessment_dict(a);
  }
  add_income_figures(d, c, p);
  return d;
}

}  // namespace

void bind_train(py::module_& m) {
  m.def("train", &py_train, py::arg("algo"), py::arg("preset"), py::arg("env"), py::arg("episodes"), py::arg("seed"),
        py::arg("agent_seed"), py::arg("params"), py::arg("callback"));
  m.def("solve", &py_solve, py::arg("env"));
  m.def("evaluate", &py_evaluate, py::arg("policy"), py::arg("env"));
  m.def("algorithms", [] {
    // The deep agents are a plugin loaded on first use: loaded here, so that they are listed
    // with their parameters; where it cannot be loaded they are listed as unavailable, with why.
    std::vector<std::pair<const DeepAlgorithm*, std::string>> missing;
    for (const DeepAlgorithm& deep : kDeepAlgorithms) {
      try {
        (void)is_registered_algorithm(deep.name);
      } catch (const Error& e) {
        missing.emplace_back(&deep, e.what());
      }
    }
    py::list out;
    for (const AlgorithmInfo* a : algorithms()) {
      py::dict d;
      d["name"] = a->name;
      d["description"] = a->description;
      d["kind"] = algo_kind_name(a->kind);
      d["available"] = true;
      // The registry's parameters (smarttaxi.optuna builds search spaces from them).
      py::list params;
      for (const ParamInfo& p : a->params) {
        py::dict q;
        q["name"] = p.name;
        q["help"] = p.help;
        q["default"] = p.default_text;
        q["range"] = p.range;
        q["own"] = p.own;
        q["whole"] = p.whole;
        q["min"] = p.min;
        q["max"] = p.max;
        params.append(q);
      }
      d["params"] = params;
      out.append(d);
    }
    for (const auto& [deep, why] : missing) {
      py::dict d;
      d["name"] = deep->name;
      d["description"] = deep->description;
      d["kind"] = algo_kind_name(AlgoKind::learning);
      d["available"] = false;
      d["unavailable_because"] = why;
      d["params"] = py::list();
      out.append(d);
    }
    return out;
  });
}
