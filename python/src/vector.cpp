// smarttaxi._core.VectorCore: N Taxi envs stepped in lockstep with Gymnasium's SyncVectorEnv
// semantics (autoreset modes next_step, same_step, disabled), the loop in C++ without the GIL,
// writing straight into the NumPy arrays it returns.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "common.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/taxi.hpp"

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

Seed seed_of(const py::handle& obj) {
  if (PyFloat_Check(obj.ptr()) || PyBool_Check(obj.ptr()) || !PyIndex_Check(obj.ptr())) {
    throw py::type_error("seed must be a non-negative int, a list of them, or None");
  }
  py::object i = py::reinterpret_steal<py::object>(PyNumber_Index(obj.ptr()));
  return Seed::parse(std::string(py::str(i)));
}

class VectorCore {
 public:
  VectorCore(int num_envs, const std::string& version, bool is_rainy, bool fickle, double rainy_probability,
             double fickle_probability, const std::string& autoreset_mode, int max_episode_steps)
      : mode_(parse_autoreset(autoreset_mode)) {
    if (num_envs < 1) throw Error("num_envs must be >= 1, got " + std::to_string(num_envs));
    if (max_episode_steps < 0) throw Error("max_episode_steps must be >= 0 (0 = no time limit)");
    const TaxiModelPtr model = make_taxi_model(
        python::taxi_config(version, is_rainy, fickle, rainy_probability, fickle_probability, max_episode_steps));
    envs_.assign(static_cast<std::size_t>(num_envs), TaxiEnv(model));
    done_.assign(envs_.size(), 0);
  }

  int num_envs() const { return static_cast<int>(envs_.size()); }

  /// reset(seed=..., options=...): seed None, an int (sub-env i gets seed + i) or a list.
  py::tuple reset(const py::object& seed, const py::object& reset_mask) {
    const std::size_t n = envs_.size();
    std::vector<std::optional<Seed>> seeds(n);
    if (!seed.is_none()) {
      if (py::isinstance<py::list>(seed) || py::isinstance<py::tuple>(seed)) {
        py::sequence seq = seed;
        if (seq.size() != n) {
          throw py::value_error("If seeds are passed as a list the length must match num_envs=" + std::to_string(n) +
                                " but got length=" + std::to_string(seq.size()) + ".");
        }
        for (std::size_t i = 0; i < n; ++i) {
          if (!seq[i].is_none()) seeds[i] = seed_of(seq[i]);
        }
      } else {
        seed_of(seed);  // the type check
        py::object base = py::reinterpret_steal<py::object>(PyNumber_Index(seed.ptr()));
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
    if (obs_.empty()) obs_.assign(n, 0);
    for (std::size_t i = 0; i < n; ++i) {
      if (!which[i]) continue;
      const ResetResult r = seeds[i] ? envs_[i].reset(*seeds[i]) : envs_[i].reset();
      obs_[i] = r.obs;
      done_[i] = 0;
      prob.mutable_data()[i] = r.prob;
      write_mask_row(mask.mutable_data() + i * 6, r.action_mask);
      present.mutable_data()[i] = true;
    }
    py::array_t<std::int64_t> obs(N);
    for (std::size_t i = 0; i < n; ++i) obs.mutable_data()[i] = obs_[i];
    py::dict infos;
    infos["prob"] = prob;
    infos["_prob"] = present;
    infos["action_mask"] = mask;
    infos["_action_mask"] = copy_bools(present);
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
      if (mode_ == Autoreset::disabled && done_[i]) {
        throw py::value_error("sub-env " + std::to_string(i) +
                              " has ended and autoreset_mode is disabled: reset it first with "
                              "reset(options={'reset_mask': mask})");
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
    ended_.clear();
    {
      py::gil_scoped_release release;
      for (std::size_t i = 0; i < n; ++i) {
        TaxiEnv& e = envs_[i];
        if (mode_ == Autoreset::next_step && done_[i]) {
          const ResetResult x = e.reset();
          o[i] = x.obs;
          r[i] = 0.0;
          te[i] = false;
          tr[i] = false;
          p[i] = x.prob;
          write_mask_row(mk + i * 6, x.action_mask);
          done_[i] = 0;
          continue;
        }
        const StepResult x = e.step_unchecked(static_cast<std::uint32_t>(act[i]));
        r[i] = x.reward;
        te[i] = x.terminated;
        tr[i] = x.truncated;
        done_[i] = (x.terminated || x.truncated) ? 1 : 0;
        if (mode_ == Autoreset::same_step && done_[i]) {
          ended_.push_back({i, x.obs, x.prob, x.action_mask});
          const ResetResult y = e.reset();
          o[i] = y.obs;
          p[i] = y.prob;
          write_mask_row(mk + i * 6, y.action_mask);
          done_[i] = 0;
          continue;
        }
        o[i] = x.obs;
        p[i] = x.prob;
        write_mask_row(mk + i * 6, x.action_mask);
      }
    }
    py::dict infos;
    if (!ended_.empty()) {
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
      for (const Ended& x : ended_) {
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
      infos["final_obs"] = final_obs;
      infos["_final_obs"] = copy_bools(has_final);
      infos["final_info"] = final_info;
      infos["_final_info"] = has_final;
    }
    infos["prob"] = prob;
    infos["_prob"] = all_true(N);
    infos["action_mask"] = mask;
    infos["_action_mask"] = all_true(N);
    return py::make_tuple(obs, rew, term, trunc, infos);
  }

  /// Sub-env i's PCG64 state bytes and episode state, for pickling.
  py::bytes get_state() const {
    ByteWriter w;
    w.put(static_cast<std::uint8_t>(reset_once_));
    for (std::size_t i = 0; i < envs_.size(); ++i) {
      envs_[i].save_state(w);
      w.put(static_cast<std::uint8_t>(done_[i]));
      w.put(obs_.empty() ? 0U : obs_[i]);
    }
    return py::bytes(w.bytes());
  }
  void set_state(const py::bytes& b) {
    const std::string s = b;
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
  struct Ended {
    std::size_t i;
    std::uint32_t obs;
    double prob;
    std::uint8_t mask;
  };

  Autoreset mode_;
  std::vector<TaxiEnv> envs_;
  std::vector<char> done_;
  std::vector<std::uint32_t> obs_;
  std::vector<Ended> ended_;
  bool reset_once_ = false;
  py::object reset_needed_ = py::module_::import("builtins").attr("RuntimeError");
};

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
}
